//! NumPy arrays in `.npy`/`.npz` files (npyz): read any numeric dtype as f64, write f64/i64.

use std::io::{Read, Seek, Write};
use std::path::Path;

use npyz::npz::NpzArchive;
use npyz::{TypeChar, WriterBuilder};

use super::IoError;

/// A dense C-order array of f64 with its shape.
#[derive(Debug, Clone, PartialEq)]
pub struct NpArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

impl NpArray {
    pub fn new(shape: Vec<usize>, data: Vec<f64>) -> Self {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        Self { shape, data }
    }

    pub fn scalar(v: f64) -> Self {
        Self { shape: vec![], data: vec![v] }
    }
}

/// Reads one `.npy` stream of a numeric dtype into f64.
pub fn read_npy<R: Read>(npy: npyz::NpyFile<R>, path: &Path, key: &str) -> Result<NpArray, IoError> {
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let bad = |reason: String| IoError::Key { path: path.to_path_buf(), key: key.to_string(), reason };
    let dtype = npy.dtype();
    let npyz::DType::Plain(ts) = &dtype else {
        return Err(bad(format!("unsupported dtype {}", dtype.descr())));
    };
    let io = |e: std::io::Error| bad(format!("data cannot be read ({e}); the file may be truncated"));
    let data: Vec<f64> = match (ts.type_char(), ts.size_field()) {
        (TypeChar::Float, 8) => npy.into_vec::<f64>().map_err(io)?,
        (TypeChar::Float, 4) => npy.into_vec::<f32>().map_err(io)?.into_iter().map(f64::from).collect(),
        (TypeChar::Int, 8) => npy.into_vec::<i64>().map_err(io)?.into_iter().map(|v| v as f64).collect(),
        (TypeChar::Int, 4) => npy.into_vec::<i32>().map_err(io)?.into_iter().map(f64::from).collect(),
        (TypeChar::Uint, 1) => npy.into_vec::<u8>().map_err(io)?.into_iter().map(f64::from).collect(),
        (TypeChar::Bool, 1) => npy.into_vec::<bool>().map_err(io)?.into_iter().map(|b| if b { 1.0 } else { 0.0 }).collect(),
        _ => return Err(bad(format!("unsupported dtype {}", dtype.descr()))),
    };
    if data.len() != shape.iter().product::<usize>() {
        return Err(bad(format!("holds {} values for shape {:?}", data.len(), shape)));
    }
    Ok(NpArray { shape, data })
}

/// Opens an `.npz` archive, naming the file on failure.
pub fn open_npz(path: &Path) -> Result<NpzArchive<std::io::BufReader<std::fs::File>>, IoError> {
    NpzArchive::open(path).map_err(|e| IoError::Unreadable {
        path: path.to_path_buf(),
        reason: format!("not a readable .npz archive ({e}); the file may be truncated or corrupt"),
    })
}

/// Reads every array of an `.npz` archive.
pub fn read_npz_all<R: Read + Seek>(npz: &mut NpzArchive<R>, path: &Path) -> Result<Vec<(String, NpArray)>, IoError> {
    let names: Vec<String> = npz.array_names().map(str::to_string).collect();
    let mut out = Vec::with_capacity(names.len());
    for name in names {
        let npy = npz
            .by_name(&name)
            .map_err(|e| IoError::Key { path: path.to_path_buf(), key: name.clone(), reason: format!("cannot be read ({e})") })?
            .ok_or_else(|| IoError::Key { path: path.to_path_buf(), key: name.clone(), reason: "listed but absent".into() })?;
        let arr = read_npy(npy, path, &name)?;
        out.push((name, arr));
    }
    Ok(out)
}

/// Writes arrays into a new `.npz` (deflate-compressed), as f64 or, for `int_keys`, i64.
pub fn write_npz<W: Write + Seek>(writer: W, arrays: &[(String, NpArray)], int_keys: &[&str]) -> std::io::Result<()> {
    let mut npz = npyz::npz::NpzWriter::new(writer);
    let options = zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, arr) in arrays {
        let shape: Vec<u64> = arr.shape.iter().map(|&s| s as u64).collect();
        if int_keys.contains(&name.as_str()) {
            let mut w = npz.array::<i64>(name, options)?.default_dtype().shape(&shape).begin_nd()?;
            w.extend(arr.data.iter().map(|&v| v as i64))?;
            w.finish()?;
        } else {
            let mut w = npz.array::<f64>(name, options)?.default_dtype().shape(&shape).begin_nd()?;
            w.extend(arr.data.iter().copied())?;
            w.finish()?;
        }
    }
    Ok(())
}

/// Writes an `.npz` file atomically: to `<name>.npz.partial`, then renamed (no partial file on
/// failure).
pub fn write_npz_file(path: &Path, arrays: &[(String, NpArray)], int_keys: &[&str]) -> Result<(), IoError> {
    let werr = |e: std::io::Error| IoError::Write { path: path.to_path_buf(), reason: e.to_string() };
    let tmp = path.with_extension("npz.partial");
    let file = std::fs::File::create(&tmp).map_err(werr)?;
    let result = write_npz(std::io::BufWriter::new(file), arrays, int_keys).and_then(|_| std::fs::rename(&tmp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(werr(e));
    }
    Ok(())
}
