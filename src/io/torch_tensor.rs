//! Reads a tensor saved with `torch.save` (the zip format: `<name>/data.pkl` + `<name>/data/<key>`)
//! without torch. Written by hand because no maintained crate decodes torch's persistent-id
//! tensor records short of a whole ML framework (candle); it interprets only the pickle opcodes
//! `torch.save` emits for tensors, lists, tuples and dicts, and refuses any other global, so a
//! malicious pickle cannot run code.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use super::IoError;
use super::np_array::NpArray;

/// A decoded pickle value (payloads of scalars are kept though only tensors are returned).
#[derive(Debug, Clone)]
#[allow(dead_code)]
enum Value {
    Mark,
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
    Global(String),
    Storage { dtype: String, key: String },
    Tensor(NpArray),
}

struct Pickle<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
    storages: &'a dyn Fn(&str, &str) -> Result<Vec<f64>, IoError>,
}

impl<'a> Pickle<'a> {
    fn err(&self, reason: impl Into<String>) -> IoError {
        IoError::Content { path: self.path.to_path_buf(), reason: format!("torch pickle at byte {}: {}", self.pos, reason.into()) }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], IoError> {
        if self.pos + n > self.bytes.len() {
            return Err(self.err("unexpected end; the file is truncated"));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, IoError> {
        Ok(self.take(1)?[0])
    }

    fn u32(&mut self) -> Result<u32, IoError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }

    fn line(&mut self) -> Result<String, IoError> {
        let start = self.pos;
        while self.u8()? != b'\n' {}
        Ok(String::from_utf8_lossy(&self.bytes[start..self.pos - 1]).into_owned())
    }

    fn string(&mut self, n: usize) -> Result<String, IoError> {
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err("string is not UTF-8"))
    }

    /// Runs the pickle machine to STOP and returns the top value.
    fn run(&mut self) -> Result<Value, IoError> {
        let mut stack: Vec<Value> = Vec::new();
        let mut memo: HashMap<u32, Value> = HashMap::new();
        let pop = |stack: &mut Vec<Value>, p: &Pickle| stack.pop().ok_or_else(|| p.err("stack underflow"));
        let pop_mark = |stack: &mut Vec<Value>, p: &Pickle| -> Result<Vec<Value>, IoError> {
            let m = stack.iter().rposition(|v| matches!(v, Value::Mark)).ok_or_else(|| p.err("no MARK on the stack"))?;
            let items = stack.split_off(m + 1);
            stack.pop();
            Ok(items)
        };
        loop {
            let op = self.u8()?;
            match op {
                0x80 => {
                    self.u8()?;
                } // PROTO
                0x95 => {
                    self.take(8)?;
                } // FRAME
                b'(' => stack.push(Value::Mark),
                b'N' => stack.push(Value::None),
                0x88 => stack.push(Value::Bool(true)),
                0x89 => stack.push(Value::Bool(false)),
                b'J' => {
                    let v = i32::from_le_bytes(self.take(4)?.try_into().unwrap());
                    stack.push(Value::Int(v as i64))
                }
                b'K' => {
                    let v = self.u8()?;
                    stack.push(Value::Int(v as i64))
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.take(2)?.try_into().unwrap());
                    stack.push(Value::Int(v as i64))
                }
                0x8a => {
                    let n = self.u8()? as usize;
                    let b = self.take(n)?;
                    if n > 8 {
                        return Err(self.err("integer wider than 64 bits"));
                    }
                    let mut v: i64 = 0;
                    for (i, byte) in b.iter().enumerate() {
                        v |= (*byte as i64) << (8 * i);
                    }
                    if n > 0 && n < 8 && b[n - 1] & 0x80 != 0 {
                        v -= 1i64 << (8 * n);
                    }
                    stack.push(Value::Int(v))
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.take(8)?.try_into().unwrap());
                    stack.push(Value::Float(v))
                }
                b'X' => {
                    let n = self.u32()? as usize;
                    let s = self.string(n)?;
                    stack.push(Value::Str(s))
                }
                0x8c => {
                    let n = self.u8()? as usize;
                    let s = self.string(n)?;
                    stack.push(Value::Str(s))
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    stack.push(Value::Global(format!("{module}.{name}")))
                }
                0x93 => {
                    let name = pop(&mut stack, self)?;
                    let module = pop(&mut stack, self)?;
                    match (module, name) {
                        (Value::Str(m), Value::Str(n)) => stack.push(Value::Global(format!("{m}.{n}"))),
                        _ => return Err(self.err("STACK_GLOBAL needs two strings")),
                    }
                }
                b'q' => {
                    let k = self.u8()? as u32;
                    memo.insert(k, stack.last().cloned().ok_or_else(|| self.err("BINPUT on empty stack"))?);
                }
                b'r' => {
                    let k = self.u32()?;
                    memo.insert(k, stack.last().cloned().ok_or_else(|| self.err("LONG_BINPUT on empty stack"))?);
                }
                0x94 => {
                    let k = memo.len() as u32;
                    memo.insert(k, stack.last().cloned().ok_or_else(|| self.err("MEMOIZE on empty stack"))?);
                }
                b'h' | b'j' => {
                    let k = if op == b'h' { self.u8()? as u32 } else { self.u32()? };
                    stack.push(memo.get(&k).cloned().ok_or_else(|| self.err(format!("memo {k} is unset")))?)
                }
                b')' => stack.push(Value::Tuple(vec![])),
                b']' => stack.push(Value::List(vec![])),
                b'}' => stack.push(Value::Dict(vec![])),
                b't' => {
                    let items = pop_mark(&mut stack, self)?;
                    stack.push(Value::Tuple(items))
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    if stack.len() < n {
                        return Err(self.err("stack underflow"));
                    }
                    let items = stack.split_off(stack.len() - n);
                    stack.push(Value::Tuple(items))
                }
                b'a' | b'e' => {
                    let items = if op == b'a' { vec![pop(&mut stack, self)?] } else { pop_mark(&mut stack, self)? };
                    match stack.last_mut() {
                        Some(Value::List(l)) => l.extend(items),
                        _ => return Err(self.err("APPEND to a non-list")),
                    }
                }
                b's' | b'u' => {
                    let items = if op == b's' {
                        let v = pop(&mut stack, self)?;
                        let k = pop(&mut stack, self)?;
                        vec![k, v]
                    } else {
                        pop_mark(&mut stack, self)?
                    };
                    match stack.last_mut() {
                        Some(Value::Dict(d)) => {
                            let mut it = items.into_iter();
                            while let (Some(k), Some(v)) = (it.next(), it.next()) {
                                d.push((k, v));
                            }
                        }
                        _ => return Err(self.err("SETITEM on a non-dict")),
                    }
                }
                b'Q' => {
                    // persistent id: ('storage', <dtype global>, key, location, numel)
                    let pid = pop(&mut stack, self)?;
                    let Value::Tuple(t) = pid else { return Err(self.err("persistent id is not a tuple")) };
                    match (t.first(), t.get(1), t.get(2)) {
                        (Some(Value::Str(s)), Some(Value::Global(dtype)), Some(Value::Str(key))) if s == "storage" => {
                            stack.push(Value::Storage { dtype: dtype.clone(), key: key.clone() })
                        }
                        _ => return Err(self.err("persistent id is not a torch storage record")),
                    }
                }
                b'R' => {
                    let args = pop(&mut stack, self)?;
                    let func = pop(&mut stack, self)?;
                    let Value::Tuple(args) = args else { return Err(self.err("REDUCE arguments are not a tuple")) };
                    let result = match func {
                        Value::Global(g) if g == "torch._utils._rebuild_tensor_v2" => self.rebuild_tensor(&args)?,
                        Value::Global(g) if g == "collections.OrderedDict" => Value::Dict(vec![]),
                        Value::Global(g) => return Err(self.err(format!("refusing to call '{g}': only tensors, lists and dicts are read"))),
                        _ => return Err(self.err("REDUCE on a non-global")),
                    };
                    stack.push(result)
                }
                b'b' => {
                    // BUILD: state for an object; tensors and dicts here take none that matters
                    pop(&mut stack, self)?;
                }
                b'.' => return pop(&mut stack, self),
                other => return Err(self.err(format!("unsupported pickle opcode 0x{other:02x}"))),
            }
        }
    }

    /// `_rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks)` → dense array.
    fn rebuild_tensor(&self, args: &[Value]) -> Result<Value, IoError> {
        let ints = |v: Option<&Value>| -> Option<Vec<usize>> {
            match v? {
                Value::Tuple(t) => t.iter().map(|x| if let Value::Int(i) = x { usize::try_from(*i).ok() } else { None }).collect(),
                _ => None,
            }
        };
        let (Some(Value::Storage { dtype, key }), Some(Value::Int(offset)), Some(size), Some(stride)) =
            (args.first(), args.get(1), ints(args.get(2)), ints(args.get(3)))
        else {
            return Err(self.err("tensor record is not (storage, offset, size, stride, ...)"));
        };
        let storage = (self.storages)(dtype, key)?;
        let n: usize = size.iter().product();
        let mut data = Vec::with_capacity(n);
        let mut idx = vec![0usize; size.len()];
        for _ in 0..n {
            let at = *offset as usize + idx.iter().zip(&stride).map(|(i, s)| i * s).sum::<usize>();
            data.push(*storage.get(at).ok_or_else(|| self.err(format!("tensor reaches element {at} of a {}-element storage", storage.len())))?);
            for d in (0..size.len()).rev() {
                idx[d] += 1;
                if idx[d] < size[d] {
                    break;
                }
                idx[d] = 0;
            }
        }
        Ok(Value::Tensor(NpArray::new(size, data)))
    }
}

/// Reads the first tensor of a `torch.save` file: the top object itself, or the first tensor
/// value of a top-level dict/list (float32, float64 and int64 storages).
pub fn read_torch_tensor(path: &Path) -> Result<NpArray, IoError> {
    let file = std::fs::File::open(path).map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| IoError::Content { path: path.to_path_buf(), reason: format!("not a torch zip archive ({e}); legacy non-zip torch files are not supported, re-save with torch>=1.6") })?;
    let names: Vec<String> = zip.file_names().map(String::from).collect();
    let pkl = names
        .iter()
        .find(|n| n.ends_with("/data.pkl") || *n == "data.pkl")
        .cloned()
        .ok_or_else(|| IoError::Content { path: path.to_path_buf(), reason: "no data.pkl in the archive; not a torch.save file".into() })?;
    let prefix = pkl.trim_end_matches("data.pkl").to_string();
    let read_entry = |zip: &mut zip::ZipArchive<std::fs::File>, name: &str| -> Result<Vec<u8>, IoError> {
        let mut f = zip.by_name(name).map_err(|e| IoError::Content { path: path.to_path_buf(), reason: format!("archive entry {name}: {e}") })?;
        let mut buf = Vec::new();
        f.read_to_end(&mut buf).map_err(|e| IoError::Content { path: path.to_path_buf(), reason: format!("archive entry {name} cannot be read ({e}); the file may be truncated") })?;
        Ok(buf)
    };
    if let Some(bo) = names.iter().find(|n| n.ends_with("/byteorder")).cloned() {
        let order = read_entry(&mut zip, &bo)?;
        if order.trim_ascii() != b"little" {
            return Err(IoError::Content { path: path.to_path_buf(), reason: format!("byte order '{}' is not supported", String::from_utf8_lossy(&order)) });
        }
    }
    let pickle_bytes = read_entry(&mut zip, &pkl)?;
    let zip = std::cell::RefCell::new(zip);
    let storages = |dtype: &str, key: &str| -> Result<Vec<f64>, IoError> {
        let bytes = read_entry(&mut zip.borrow_mut(), &format!("{prefix}data/{key}"))?;
        let bad = |w: usize| IoError::Content { path: path.to_path_buf(), reason: format!("storage {key} has {} bytes, not a multiple of {w}", bytes.len()) };
        Ok(match dtype {
            "torch.FloatStorage" => {
                if bytes.len() % 4 != 0 { return Err(bad(4)); }
                bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect()
            }
            "torch.DoubleStorage" => {
                if bytes.len() % 8 != 0 { return Err(bad(8)); }
                bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
            }
            "torch.LongStorage" => {
                if bytes.len() % 8 != 0 { return Err(bad(8)); }
                bytes.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64).collect()
            }
            other => {
                return Err(IoError::Content {
                    path: path.to_path_buf(),
                    reason: format!("tensor dtype {other} is not supported; valid: torch.FloatStorage, torch.DoubleStorage, torch.LongStorage"),
                })
            }
        })
    };
    let mut machine = Pickle { bytes: &pickle_bytes, pos: 0, path, storages: &storages };
    let top = machine.run()?;
    let found = match top {
        Value::Tensor(t) => Some(t),
        Value::Dict(d) => d.into_iter().find_map(|(_, v)| if let Value::Tensor(t) = v { Some(t) } else { None }),
        Value::List(l) | Value::Tuple(l) => l.into_iter().find_map(|v| if let Value::Tensor(t) = v { Some(t) } else { None }),
        _ => None,
    };
    found.ok_or_else(|| IoError::Content { path: path.to_path_buf(), reason: "the torch file holds no tensor".into() })
}
