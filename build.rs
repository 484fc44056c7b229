//! Links the binary against the libpython that pyo3 was configured with (pyenv's shared
//! libpython), not whichever libpython the system loader finds first.
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
