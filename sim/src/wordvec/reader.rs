//! The streaming reader of word-vector text files (GloVe, fastText `.vec`).
//!
//! The format, line by line:
//!
//! - A first line of exactly two unsigned integers `N D` is a fastText header: the
//!   file holds `N` vector lines of dimension `D`. Without it (GloVe) the first vector
//!   line fixes `D`: its values are the longest run of numbers at its end, after at
//!   least one token of word.
//! - A vector line is `word v1 .. vD`, read from the right: its last `D` tokens are
//!   the values and everything before them, inner spaces kept, is the word, so
//!   glove.840B's words with spaces (`. . .`, `at name@domain.com`) are taken whole.
//!   fastText words never hold spaces, so in a file with a header a word whose last
//!   token is a number is a line with too many values, an error.
//! - Blank lines are skipped; a word that occurs twice keeps its first vector (GloVe
//!   files have no duplicates; some crawled fastText files do).
//!
//! With [`Keep::Words`] only the lines whose first token starts a kept word are parsed:
//! finding a line's end and its first space is all the work another line costs, so a
//! file of millions of words streams at the speed of reading it and memory holds one
//! read buffer and the kept rows.

use super::{WordVecError, WordVectors};
use std::collections::{HashMap, HashSet};
use std::io::Read;
use std::path::Path;

/// Which words a read keeps.
pub(super) enum Keep {
    /// Every word of the file (the shipped vectors, small files, tests).
    All,
    /// These words only.
    Words(HashSet<String>),
}

/// What a streamed read saw of the file itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SourceFile {
    /// Bytes read.
    pub bytes: u64,
    /// CRC-32 (IEEE) of every byte read.
    pub crc32: u32,
}

/// The read chunk: 256 KiB, small enough that a chunk the reading thread has just
/// filled is still in the shared cache when this thread takes its checksum and finds
/// its lines (4 MiB chunks were 1.9x a plain read of the file, 256 KiB 1.2-1.35x;
/// `cargo bench -p sim --bench wordvec`, docs/PERFORMANCE.md).
const CHUNK_BYTES: usize = 256 << 10;
/// Chunks in flight between the reading thread and the parsing one (2 MiB in all).
const CHUNKS_IN_FLIGHT: usize = 8;

/// Streams `path` through a [`VectorReader`] that keeps `keep`. A second thread reads
/// the file in chunks (the system calls and the kernel's copy) while this one takes
/// each chunk's CRC-32 and finds its lines with a SIMD newline search, so the file is
/// read once, at about the speed of reading it, with [`CHUNKS_IN_FLIGHT`] chunks of
/// memory.
pub(super) fn read_file(
    path: &Path,
    keep: Keep,
) -> Result<(WordVectors, SourceFile), WordVecError> {
    read_file_in_chunks(path, keep, CHUNK_BYTES)
}

/// A chunk of the file: a buffer and how many of its bytes were read.
type Chunk = (ChunkBuffer, usize);

/// Bytes in a memory page (x86-64, aarch64's usual size).
const PAGE_BYTES: usize = 4096;

/// A read buffer whose data starts half a page past a page boundary. The kernel copies
/// a file's data out of page-aligned page-cache pages, and on AMD Zen CPUs its copy
/// into a destination at nearly the same offset within a page runs about five times
/// slower. A fresh allocation this large comes from `mmap`, 16 bytes into a page:
/// reading a 1.13 GB file into one took 0.50 s, at any other offset 0.10 s (measured
/// here; docs/PERFORMANCE.md, "Word vectors").
struct ChunkBuffer {
    bytes: Vec<u8>,
    start: usize,
    len: usize,
}

impl ChunkBuffer {
    fn new(len: usize) -> ChunkBuffer {
        let bytes = vec![0u8; len + PAGE_BYTES];
        let offset = bytes.as_ptr() as usize % PAGE_BYTES;
        let start = (PAGE_BYTES + PAGE_BYTES / 2 - offset) % PAGE_BYTES;
        ChunkBuffer { bytes, start, len }
    }

    fn data(&self) -> &[u8] {
        &self.bytes[self.start..self.start + self.len]
    }

    fn data_mut(&mut self) -> &mut [u8] {
        &mut self.bytes[self.start..self.start + self.len]
    }
}

/// [`read_file`] with chunks of `chunk` bytes.
fn read_file_in_chunks(
    path: &Path,
    keep: Keep,
    chunk: usize,
) -> Result<(WordVectors, SourceFile), WordVecError> {
    let io_error = |source| WordVecError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io_error)?;
    let mut reader = VectorReader::new(&path.display().to_string(), keep);
    let (full_tx, full_rx) =
        std::sync::mpsc::sync_channel::<std::io::Result<Chunk>>(CHUNKS_IN_FLIGHT);
    let (free_tx, free_rx) = std::sync::mpsc::channel::<ChunkBuffer>();
    for _ in 0..CHUNKS_IN_FLIGHT {
        // Cannot fail: the receiver is alive.
        let _ = free_tx.send(ChunkBuffer::new(chunk.max(1)));
    }
    std::thread::scope(|scope| {
        scope.spawn(move || read_chunks(file, &free_rx, &full_tx));
        // This side's ends of both channels move in here: however it returns, they are
        // dropped before the scope joins the reading thread, which then stops (its
        // next send or receive fails) instead of waiting for room forever.
        let (full_rx, free_tx) = (full_rx, free_tx);
        let mut hasher = crc32fast::Hasher::new();
        let mut bytes = 0u64;
        // The start of a line whose end is in a later chunk.
        let mut carry: Vec<u8> = Vec::new();
        // The reading thread ends the stream when the file ends or a read fails.
        while let Some(received) = receive(&full_rx) {
            let (buffer, len) = received.map_err(io_error)?;
            let data = &buffer.data()[..len];
            hasher.update(data);
            bytes += len as u64;
            let mut line_start = 0;
            for newline in memchr::memchr_iter(b'\n', data) {
                if carry.is_empty() {
                    reader.line(&data[line_start..newline])?;
                } else {
                    carry.extend_from_slice(&data[..newline]);
                    reader.line(&carry)?;
                    carry.clear();
                }
                line_start = newline + 1;
            }
            carry.extend_from_slice(&data[line_start..]);
            // The reading thread may have stopped (a failed read): nothing to return to.
            let _ = free_tx.send(buffer);
        }
        if !carry.is_empty() {
            reader.line(&carry)?;
        }
        let source = SourceFile {
            bytes,
            crc32: hasher.finalize(),
        };
        reader.finish().map(|vectors| (vectors, source))
    })
}

/// The next message, or `None` once the sender is gone. Polls (yielding the core)
/// for about a millisecond before it sleeps on the channel: the two threads hand
/// each other a chunk thousands of times per file, and waking a sleeping thread can
/// cost more than its chunk's work (a first read of a 1.13 GB file took 0.8 s with
/// sleeping hand-overs, 0.13-0.2 s once the threads were warm).
fn receive<T>(channel: &std::sync::mpsc::Receiver<T>) -> Option<T> {
    use std::sync::mpsc::TryRecvError;
    for _ in 0..POLLS_BEFORE_SLEEPING {
        match channel.try_recv() {
            Ok(message) => return Some(message),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) => std::thread::yield_now(),
        }
    }
    channel.recv().ok()
}

/// How many times [`receive`] polls before it sleeps (a yield is about a microsecond).
const POLLS_BEFORE_SLEEPING: usize = 1000;

/// The reading thread: fills each free buffer from `file` and sends it on, until the
/// file ends (the stream closes), a read fails (the error is sent) or the parsing
/// thread stops listening.
fn read_chunks(
    mut file: std::fs::File,
    free: &std::sync::mpsc::Receiver<ChunkBuffer>,
    full: &std::sync::mpsc::SyncSender<std::io::Result<Chunk>>,
) {
    while let Some(mut buffer) = receive(free) {
        let mut len = 0;
        let data = buffer.data_mut();
        while len < data.len() {
            match file.read(&mut data[len..]) {
                Ok(0) => break,
                Ok(read) => len += read,
                Err(error) if error.kind() == std::io::ErrorKind::Interrupted => {}
                Err(error) => {
                    let _ = full.send(Err(error));
                    return;
                }
            }
        }
        if len == 0 || full.send(Ok((buffer, len))).is_err() {
            return;
        }
    }
}

/// Reads word-vector text one line at a time (see the module's documentation).
pub(super) struct VectorReader {
    origin: String,
    keep: Keep,
    /// The first tokens of the kept words (a word with spaces starts with one).
    first_tokens: HashSet<Vec<u8>>,
    /// 1-based number of the last line given, blank lines and the header included.
    line_number: usize,
    /// Whether a non-blank line was seen (the header can only be the first).
    seen_content: bool,
    header: Option<(usize, usize)>,
    dim: Option<usize>,
    vector_lines: usize,
    rows: HashMap<String, usize>,
    values: Vec<f32>,
}

impl VectorReader {
    pub(super) fn new(origin: &str, keep: Keep) -> VectorReader {
        let first_tokens = match &keep {
            Keep::All => HashSet::new(),
            Keep::Words(words) => words
                .iter()
                .filter_map(|word| word.split_ascii_whitespace().next())
                .map(|token| token.as_bytes().to_vec())
                .collect(),
        };
        VectorReader {
            origin: origin.to_string(),
            keep,
            first_tokens,
            line_number: 0,
            seen_content: false,
            header: None,
            dim: None,
            vector_lines: 0,
            rows: HashMap::new(),
            values: Vec::new(),
        }
    }

    /// Takes one line, without its `\n`.
    pub(super) fn line(&mut self, line: &[u8]) -> Result<(), WordVecError> {
        self.line_number += 1;
        let line = line.trim_ascii_end();
        let Some(first) = line.split(u8::is_ascii_whitespace).find(|t| !t.is_empty()) else {
            return Ok(());
        };
        if !self.seen_content {
            self.seen_content = true;
            if let Some((count, dim)) = parse_header(line) {
                if dim == 0 {
                    return Err(WordVecError::ZeroDimension {
                        origin: self.origin.clone(),
                    });
                }
                self.header = Some((count, dim));
                self.dim = Some(dim);
                return Ok(());
            }
        }
        self.vector_lines += 1;
        let wanted_start = match self.keep {
            Keep::All => true,
            Keep::Words(_) => self.first_tokens.contains(first),
        };
        // The first vector line of a headerless file fixes the dimension, so it is
        // always read.
        if !wanted_start && self.dim.is_some() {
            return Ok(());
        }
        let text = std::str::from_utf8(line).map_err(|_| WordVecError::NotUtf8 {
            origin: self.origin.clone(),
            line: self.line_number,
        })?;
        let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
        let dim = match self.dim {
            Some(dim) => dim,
            None => {
                let dim = trailing_numbers(&tokens[1..]);
                if dim == 0 {
                    return Err(self.no_values(tokens[0]));
                }
                *self.dim.insert(dim)
            }
        };
        let (word, first_value) = self.split_line(text, &tokens, dim)?;
        let keep = match &self.keep {
            Keep::All => true,
            Keep::Words(words) => words.contains(word),
        };
        if keep && !self.rows.contains_key(word) {
            let start = self.values.len();
            for token in &tokens[first_value..] {
                let value = token
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| WordVecError::MalformedNumber {
                        origin: self.origin.clone(),
                        line: self.line_number,
                        word: word.to_string(),
                        token: token.to_string(),
                    });
                match value {
                    Ok(value) => self.values.push(value),
                    Err(error) => {
                        self.values.truncate(start);
                        return Err(error);
                    }
                }
            }
            self.rows.insert(word.to_string(), self.rows.len());
        }
        Ok(())
    }

    /// Splits a vector line of `tokens` (at least one) into its word and the index of
    /// the first of its last `dim` tokens, the values.
    fn split_line<'t>(
        &self,
        text: &'t str,
        tokens: &[&'t str],
        dim: usize,
    ) -> Result<(&'t str, usize), WordVecError> {
        if tokens.len() == 1 {
            return Err(self.no_values(tokens[0]));
        }
        if tokens.len() <= dim {
            return Err(self.wrong_dimension(tokens[0], dim, tokens.len() - 1));
        }
        let word_tokens = tokens.len() - dim;
        if self.header.is_some() && word_tokens > 1 {
            // fastText words hold no spaces: the extra tokens are values.
            return Err(self.wrong_dimension(tokens[0], dim, tokens.len() - 1));
        }
        // The word runs from its first token to the end of its last, inner spaces
        // kept. Every token is a slice of `text`, so offsets come from the pointers.
        let offset = |token: &str| token.as_ptr() as usize - text.as_ptr() as usize;
        let last = tokens[word_tokens - 1];
        let word = &text[offset(tokens[0])..offset(last) + last.len()];
        Ok((word, word_tokens))
    }

    fn no_values(&self, word: &str) -> WordVecError {
        WordVecError::NoValues {
            origin: self.origin.clone(),
            line: self.line_number,
            word: word.to_string(),
        }
    }

    fn wrong_dimension(&self, word: &str, expected: usize, found: usize) -> WordVecError {
        WordVecError::WrongDimension {
            origin: self.origin.clone(),
            line: self.line_number,
            word: word.to_string(),
            expected,
            found,
        }
    }

    /// The table, once every line was given; checks the header's word count.
    pub(super) fn finish(self) -> Result<WordVectors, WordVecError> {
        if let Some((declared, _)) = self.header
            && declared != self.vector_lines
        {
            return Err(WordVecError::HeaderCountMismatch {
                origin: self.origin,
                declared,
                found: self.vector_lines,
            });
        }
        if self.vector_lines == 0 {
            return Err(WordVecError::Empty {
                origin: self.origin,
            });
        }
        Ok(WordVectors {
            origin: self.origin,
            dim: self.dim.unwrap_or_default(),
            rows: self.rows,
            values: self.values,
        })
    }
}

/// How many of `tokens`' last tokens are numbers, in a row (`NaN` and `inf` count:
/// they are values in the wrong place, refused when the values are read).
fn trailing_numbers(tokens: &[&str]) -> usize {
    tokens
        .iter()
        .rev()
        .take_while(|token| token.parse::<f32>().is_ok())
        .count()
}

/// Recognises a fastText header: exactly two unsigned integers `N D`.
fn parse_header(line: &[u8]) -> Option<(usize, usize)> {
    let line = std::str::from_utf8(line).ok()?;
    let mut tokens = line.split_ascii_whitespace();
    let count = tokens.next()?.parse().ok()?;
    let dim = tokens.next()?.parse().ok()?;
    tokens.next().is_none().then_some((count, dim))
}

/// Reads everything `input` holds with `reader` (the unit tests' way in).
#[cfg(test)]
fn read_all(input: impl Read, keep: Keep) -> Result<WordVectors, WordVecError> {
    use std::io::BufRead;
    let mut reader = VectorReader::new("test", keep);
    for line in std::io::BufReader::new(input).split(b'\n') {
        reader.line(&line.expect("in-memory reads do not fail"))?;
    }
    reader.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(list: &[&str]) -> Keep {
        Keep::Words(list.iter().map(|w| w.to_string()).collect())
    }

    #[test]
    fn header_needs_exactly_two_integers() {
        assert_eq!(parse_header(b"3 50"), Some((3, 50)));
        assert_eq!(parse_header(b"3 50 1"), None);
        assert_eq!(parse_header(b"mug 0.5"), None);
        assert_eq!(parse_header(b"3 0.5"), None);
    }

    #[test]
    fn words_with_spaces_are_taken_whole_from_the_right() {
        let text = ". . . 1 2\nat name@domain.com 3 4\nmug 5 6\n";
        let vectors = read_all(text.as_bytes(), Keep::All).unwrap();
        assert_eq!(vectors.dim(), 2);
        assert_eq!(vectors.get(". . ."), Some(&[1.0, 2.0][..]));
        assert_eq!(vectors.get("at name@domain.com"), Some(&[3.0, 4.0][..]));
        assert_eq!(vectors.get("mug"), Some(&[5.0, 6.0][..]));
        assert_eq!(vectors.get("at"), None);
    }

    #[test]
    fn a_header_file_refuses_a_line_with_too_many_values() {
        let error = read_all("1 2\nmug 1 2 3\n".as_bytes(), Keep::All).unwrap_err();
        assert!(matches!(
            error,
            WordVecError::WrongDimension {
                line: 2,
                expected: 2,
                found: 3,
                ..
            }
        ));
    }

    #[test]
    fn only_kept_words_are_parsed_and_every_line_is_counted() {
        // The other lines' numbers are never read: a malformed one does not matter.
        let text = "4 2\ntable x y\nmug 1 2\nmug holder 3 4\ncup 5 6\n";
        let error = read_all(text.as_bytes(), words(&["mug", "cup"])).unwrap_err();
        // ... but with a header, "mug holder" (first token kept) is a line too long.
        assert!(matches!(
            error,
            WordVecError::WrongDimension { line: 4, .. }
        ));

        let text = "table x y\nmug 1 2\nmug holder 3 4\ncup 5 6\nmug 7 8\n";
        // Without a header the first line fixes the dimension, so it is read.
        let error = read_all(text.as_bytes(), words(&["mug"])).unwrap_err();
        assert!(matches!(error, WordVecError::NoValues { line: 1, .. }));

        let text = "table 0 0\nmug 1 2\nmug holder 3 4\nbed x y\ncup 5 6\nmug 7 8\n";
        let vectors = read_all(text.as_bytes(), words(&["mug", "cup"])).unwrap();
        assert_eq!(vectors.len(), 2);
        assert_eq!(vectors.get("mug"), Some(&[1.0, 2.0][..]), "the first kept");
        assert_eq!(vectors.get("cup"), Some(&[5.0, 6.0][..]));
        assert_eq!(vectors.get("table"), None);

        let error = read_all("9 2\nmug 1 2\n".as_bytes(), words(&["mug"])).unwrap_err();
        assert!(matches!(
            error,
            WordVecError::HeaderCountMismatch {
                declared: 9,
                found: 1,
                ..
            }
        ));
    }

    #[test]
    fn lines_across_chunks_read_as_a_whole_text_does() {
        let text = "mug 1 2 3\ncoffee machine 0 0 0\n\ncup 4.5 5.25 -6\r\nbowl 7 8 9";
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("v.vec");
        std::fs::write(&path, text).unwrap();
        let whole = WordVectors::parse(text, "whole").unwrap();
        // 1-byte chunks: every line crosses chunks.
        for chunk in [1, 5, 64, CHUNK_BYTES] {
            let (vectors, source) = read_file_in_chunks(&path, Keep::All, chunk)
                .unwrap_or_else(|error| panic!("chunk {chunk}: {error}"));
            assert_eq!(vectors.rows, whole.rows, "chunk {chunk}");
            assert_eq!(vectors.values, whole.values, "chunk {chunk}");
            assert_eq!(source.bytes, text.len() as u64);
            assert_eq!(source.crc32, crc32fast::hash(text.as_bytes()));
        }
    }

    #[test]
    fn a_bad_line_early_in_a_long_file_stops_the_reading_thread() {
        // Far more bytes than the chunks in flight hold, the error on line 1: the
        // reading thread must stop when the parser gives up, not wait for room.
        let mut text = String::from("mug 1 x\n");
        for i in 0..2000 {
            text.push_str(&format!("w{i} 1 2\n"));
        }
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("v.vec");
        std::fs::write(&path, &text).unwrap();
        let error = read_file_in_chunks(&path, Keep::All, 64).unwrap_err();
        assert!(
            matches!(error, WordVecError::NoValues { line: 1, .. }),
            "{error}"
        );
        let error = read_file_in_chunks(&path, Keep::All, 64 * 1024).unwrap_err();
        assert!(
            matches!(error, WordVecError::NoValues { line: 1, .. }),
            "{error}"
        );
    }

    #[test]
    fn a_kept_line_that_is_not_utf8_is_named() {
        let error = read_all(&b"mug 1 2\ncup \xff 3 4\n"[..], Keep::All).unwrap_err();
        assert!(matches!(error, WordVecError::NotUtf8 { line: 2, .. }));
        // Not kept: never decoded.
        let vectors = read_all(&b"mug 1 2\ncup\xff 3 4\n"[..], words(&["mug"])).unwrap();
        assert_eq!(vectors.len(), 1);
    }

    #[test]
    fn a_malformed_value_leaves_no_half_row() {
        let error = read_all("mug 1 2\ncup 3 x\n".as_bytes(), Keep::All).unwrap_err();
        assert!(matches!(
            error,
            WordVecError::MalformedNumber { line: 2, .. }
        ));
    }
}
