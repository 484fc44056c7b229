//! A disk cache of the links' convex hulls: building them from the G1's meshes (up to 22 000
//! vertices each) is most of the retarget's setup, and they depend on the vertices alone.
//! Entries are keyed by a hash of the exact vertex coordinates, written atomically (temporary
//! file, then rename) and checked on reading (format tag, vertex count, sizes); anything that
//! does not check out is rebuilt. The folder is `$MIMIC_CACHE_DIR`, else
//! `$XDG_CACHE_HOME/mimic/hulls`, else `~/.cache/mimic/hulls`; `MIMIC_CACHE_DIR=off` disables it.
//! No crate does this small job (a keyed file per hull), hence by hand.

use std::path::PathBuf;

/// Where hulls are kept (None: caching is off or no folder is known).
pub struct HullCache {
    dir: PathBuf,
}

/// FNV-1a over 64-bit words: stable across Rust versions (the std hasher is not).
pub fn fnv1a(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

impl HullCache {
    /// The cache folder from the environment (module doc).
    pub fn from_env() -> Option<Self> {
        let dir = match std::env::var_os("MIMIC_CACHE_DIR") {
            Some(d) if d == "off" => return None,
            Some(d) => PathBuf::from(d),
            None => match (std::env::var_os("XDG_CACHE_HOME"), std::env::var_os("HOME")) {
                (Some(x), _) if !x.is_empty() => PathBuf::from(x).join("mimic/hulls"),
                (_, Some(h)) => PathBuf::from(h).join(".cache/mimic/hulls"),
                _ => return None,
            },
        };
        Some(Self { dir })
    }

    /// A cache in this folder.
    pub fn at(dir: PathBuf) -> Self {
        Self { dir }
    }

    fn path(&self, key: u64) -> PathBuf {
        self.dir.join(format!("{key:016x}.hull"))
    }

    /// The stored bytes for `key`, if any.
    pub fn load(&self, key: u64) -> Option<Vec<u8>> {
        std::fs::read(self.path(key)).ok()
    }

    /// Stores the bytes for `key`; a folder that cannot be written only costs the rebuild.
    pub fn store(&self, key: u64, bytes: &[u8]) {
        if std::fs::create_dir_all(&self.dir).is_err() {
            return;
        }
        static WRITES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = self.dir.join(format!("{key:016x}.{}.{n}.tmp", std::process::id()));
        if std::fs::write(&tmp, bytes).is_ok() && std::fs::rename(&tmp, self.path(key)).is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
    }
}
