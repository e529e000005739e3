//! The flat tables METEOR's resources are kept in, and the file that holds them.
//!
//! The paraphrase table alone is 5 million phrase pairs: parsed from its gzip text it
//! takes seconds, so it is parsed once into sorted arrays of integers that are written
//! to one file (the resource cache) and memory-mapped on later runs. A file is a header,
//! a table of contents and named sections, each 8-byte aligned so that `u32` arrays can
//! be used in place. Loading checks every offset, so a damaged file is an error, never a
//! wrong answer or a crash.
//!
//! Written by hand: the format is a dozen arrays of integers and a header, and a
//! zero-copy serialisation library would bring more machinery than it saves here.

use rustc_hash::FxHashMap;

const MAGIC: &[u8; 16] = b"capeval-meteor\0\0";
/// Bump whenever the content or layout of a section changes.
pub const FORMAT_VERSION: u32 = 1;
/// Written in the machine's byte order: a file from a machine of the other order fails.
const BYTE_ORDER_MARK: u32 = 0x0102_0304;
const NAME_LEN: usize = 32;
const HEADER_LEN: usize = 16 + 4 + 4 + 4 + 4;
const ENTRY_LEN: usize = NAME_LEN + 8 + 8;

/// Collects named sections and lays them out as one file.
#[derive(Default)]
pub struct Writer {
    sections: Vec<(String, Vec<u8>)>,
}

impl Writer {
    pub fn bytes(&mut self, name: &str, data: Vec<u8>) {
        assert!(name.len() <= NAME_LEN, "section name {name:?} is too long");
        self.sections.push((name.to_string(), data));
    }

    pub fn u32s(&mut self, name: &str, values: &[u32]) {
        self.bytes(name, values.iter().flat_map(|v| v.to_ne_bytes()).collect());
    }

    /// The file's bytes.
    pub fn finish(self) -> Vec<u8> {
        let align = |n: usize| n.div_ceil(8) * 8;
        let mut offset = align(HEADER_LEN + ENTRY_LEN * self.sections.len());
        let mut out = Vec::with_capacity(offset);
        out.extend_from_slice(MAGIC);
        for v in [FORMAT_VERSION, BYTE_ORDER_MARK, self.sections.len() as u32, 0] {
            out.extend_from_slice(&v.to_ne_bytes());
        }
        for (name, data) in &self.sections {
            let mut field = [0u8; NAME_LEN];
            field[..name.len()].copy_from_slice(name.as_bytes());
            out.extend_from_slice(&field);
            out.extend_from_slice(&(offset as u64).to_ne_bytes());
            out.extend_from_slice(&(data.len() as u64).to_ne_bytes());
            offset = align(offset + data.len());
        }
        for (_, data) in &self.sections {
            out.resize(align(out.len()), 0);
            out.extend_from_slice(data);
        }
        out
    }
}

/// The sections of a file, by name.
pub struct Sections<'a> {
    data: &'a [u8],
    toc: FxHashMap<&'a [u8], (usize, usize)>,
}

fn read_u32(data: &[u8], at: usize) -> u32 {
    u32::from_ne_bytes(data[at..at + 4].try_into().expect("4 bytes"))
}

fn read_u64(data: &[u8], at: usize) -> u64 {
    u64::from_ne_bytes(data[at..at + 8].try_into().expect("8 bytes"))
}

impl<'a> Sections<'a> {
    /// Read the table of contents of `data` (8-byte aligned, as a mapped file is).
    pub fn parse(data: &'a [u8]) -> Result<Self, String> {
        if data.len() < HEADER_LEN || &data[..16] != MAGIC {
            return Err("not a capeval METEOR resource cache".into());
        }
        let version = read_u32(data, 16);
        if version != FORMAT_VERSION {
            return Err(format!("cache format {version}, this capeval reads {FORMAT_VERSION}"));
        }
        if read_u32(data, 20) != BYTE_ORDER_MARK {
            return Err("cache written on a machine of the other byte order".into());
        }
        let count = read_u32(data, 24) as usize;
        if data.len() < HEADER_LEN + count * ENTRY_LEN {
            return Err("cache is truncated".into());
        }
        let mut toc = FxHashMap::default();
        for i in 0..count {
            let at = HEADER_LEN + i * ENTRY_LEN;
            let field = &data[at..at + NAME_LEN];
            let name = &field[..field.iter().position(|&b| b == 0).unwrap_or(NAME_LEN)];
            let (start, len) = (read_u64(data, at + NAME_LEN), read_u64(data, at + NAME_LEN + 8));
            let end = start.checked_add(len).filter(|&e| e <= data.len() as u64);
            if end.is_none() || start % 8 != 0 {
                return Err("cache is truncated or damaged".into());
            }
            toc.insert(name, (start as usize, len as usize));
        }
        Ok(Sections { data, toc })
    }

    pub fn bytes(&self, name: &str) -> Result<&'a [u8], String> {
        let &(start, len) = self.toc.get(name.as_bytes())
            .ok_or_else(|| format!("cache has no section {name:?}"))?;
        Ok(&self.data[start..start + len])
    }

    pub fn u32s(&self, name: &str) -> Result<&'a [u32], String> {
        bytemuck::try_cast_slice(self.bytes(name)?)
            .map_err(|e| format!("cache section {name:?}: {e}"))
    }

    pub fn string_table(&self, name: &str) -> Result<StringTable<'a>, String> {
        let table = StringTable { blob: self.bytes(&format!("{name}.text"))?,
                                  at: self.u32s(&format!("{name}.at"))? };
        check_offsets(table.at, table.blob.len()).map_err(|e| format!("{name}: {e}"))?;
        Ok(table)
    }

    pub fn csr(&self, name: &str) -> Result<Csr<'a>, String> {
        let csr = Csr { at: self.u32s(&format!("{name}.at"))?,
                        values: self.u32s(&format!("{name}.values"))? };
        check_offsets(csr.at, csr.values.len()).map_err(|e| format!("{name}: {e}"))?;
        Ok(csr)
    }
}

/// Offsets start at 0, never decrease and end at `len`.
fn check_offsets(at: &[u32], len: usize) -> Result<(), String> {
    let ok = at.first() == Some(&0) && at.last().map(|&l| l as usize) == Some(len)
        && at.windows(2).all(|w| w[0] <= w[1]);
    if ok { Ok(()) } else { Err("offsets are damaged".into()) }
}

/// Sorted distinct strings; a string's id is its rank.
#[derive(Clone, Copy)]
pub struct StringTable<'a> {
    blob: &'a [u8],
    at: &'a [u32],
}

impl<'a> StringTable<'a> {
    pub fn len(&self) -> usize {
        self.at.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn get(&self, id: usize) -> &'a [u8] {
        &self.blob[self.at[id] as usize..self.at[id + 1] as usize]
    }

    pub fn find(&self, word: &str) -> Option<u32> {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            match self.get(mid).cmp(word.as_bytes()) {
                std::cmp::Ordering::Less => lo = mid + 1,
                std::cmp::Ordering::Greater => hi = mid,
                std::cmp::Ordering::Equal => return Some(mid as u32),
            }
        }
        None
    }

    /// Write `words` (any order, repeats allowed) as a table; returns each word's id.
    pub fn write<'w>(writer: &mut Writer, name: &str,
                     words: impl IntoIterator<Item = &'w str>) -> FxHashMap<&'w str, u32> {
        let mut sorted: Vec<&str> = words.into_iter().collect();
        sorted.sort_unstable();
        sorted.dedup();
        let mut blob = Vec::new();
        let mut at = vec![0u32];
        for w in &sorted {
            blob.extend_from_slice(w.as_bytes());
            at.push(blob.len() as u32);
        }
        writer.bytes(&format!("{name}.text"), blob);
        writer.u32s(&format!("{name}.at"), &at);
        sorted.into_iter().enumerate().map(|(i, w)| (w, i as u32)).collect()
    }
}

/// Rows of integers of different lengths: row i is `values[at[i]..at[i + 1]]`.
#[derive(Clone, Copy)]
pub struct Csr<'a> {
    at: &'a [u32],
    values: &'a [u32],
}

impl<'a> Csr<'a> {
    pub fn rows(&self) -> usize {
        self.at.len() - 1
    }

    pub fn row(&self, i: usize) -> &'a [u32] {
        &self.values[self.at[i] as usize..self.at[i + 1] as usize]
    }

    pub fn max_value(&self) -> Option<u32> {
        self.values.iter().copied().max()
    }

    pub fn write<R: AsRef<[u32]>>(writer: &mut Writer, name: &str,
                                  rows: impl IntoIterator<Item = R>) {
        let mut at = vec![0u32];
        let mut values = Vec::new();
        for row in rows {
            values.extend_from_slice(row.as_ref());
            at.push(values.len() as u32);
        }
        writer.u32s(&format!("{name}.at"), &at);
        writer.u32s(&format!("{name}.values"), &values);
    }
}

/// Bytes with the alignment of a mapped file: what tests and fresh builds read from.
pub struct AlignedBytes {
    words: Vec<u64>,
    len: usize,
}

impl AlignedBytes {
    pub fn new(bytes: &[u8]) -> Self {
        let mut words = vec![0u64; bytes.len().div_ceil(8)];
        bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..bytes.len()].copy_from_slice(bytes);
        AlignedBytes { words, len: bytes.len() }
    }

    pub fn as_bytes(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.words)[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_round_trip() {
        let mut w = Writer::default();
        w.bytes("text", b"hello".to_vec());
        let ids = StringTable::write(&mut w, "words", ["pear", "apple", "pear", "fig"]);
        Csr::write(&mut w, "rows", [vec![1, 2], vec![], vec![3]]);
        let file = AlignedBytes::new(&w.finish());
        let s = Sections::parse(file.as_bytes()).unwrap();
        assert_eq!(s.bytes("text").unwrap(), b"hello");
        let words = s.string_table("words").unwrap();
        assert_eq!((words.len(), words.find("fig"), words.find("kiwi")), (3, Some(1), None));
        assert_eq!(ids["pear"], 2);
        let rows = s.csr("rows").unwrap();
        assert_eq!((rows.rows(), rows.row(0), rows.row(1), rows.row(2)), (3, &[1, 2][..], &[][..], &[3][..]));
    }

    #[test]
    fn damaged_files_are_errors() {
        assert!(Sections::parse(b"not a cache at all, not at all").is_err());
        let mut w = Writer::default();
        w.u32s("n", &[1, 2, 3]);
        let mut bytes = w.finish();
        bytes.truncate(bytes.len() - 4);
        assert!(Sections::parse(AlignedBytes::new(&bytes).as_bytes()).is_err());
    }
}
