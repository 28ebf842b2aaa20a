//! Word vectors for category names: readers for the two standard text formats and
//! the 50-d GloVe vectors the project ships.
//!
//! The paper embeds each target name with fastText (100-d) and feeds it to the
//! semantic branch and to every graph node. This project ships the GloVe 6B 50-d
//! vectors (public domain, PDDL 1.0) of every word in its class names
//! (`sim/data/glove.6B.50d.categories.txt`, made by `scripts/extract_word_vectors.sh`),
//! and reads any full file a user points it at, of any size, as a stream
//! ([`WordVectors::load_category_words`] keeps only the class names' words):
//!
//! - fastText `.vec`: a first line `N D` (word count, dimension), then `word v1 .. vD`;
//! - GloVe: the same lines without the header; a word may hold spaces (glove.840B),
//!   since a line is read from the right (the format in full: [`reader`]).
//!
//! Multi-word names are split at capitals and averaged: `CoffeeMachine` is the mean
//! of `coffee` and `machine`.

pub mod reader;

use crate::catalog::{Class, NUM_CATEGORIES};
pub use reader::SourceFile;
use reader::{Keep, VectorReader, read_file};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// The shipped vectors: GloVe 6B 50-d rows for every word of every class name.
const BUILTIN_TEXT: &str = include_str!("../../data/glove.6B.50d.categories.txt");

/// Where the shipped vectors come from, as named in error messages.
const BUILTIN_ORIGIN: &str = "sim/data/glove.6B.50d.categories.txt";

/// Dimension of the shipped vectors (GloVe 6B comes in 50/100/200/300; 50 keeps
/// the repository and the model's word-vector layers small).
pub const BUILTIN_DIM: usize = 50;

/// Everything that can go wrong reading word vectors or embedding a name. Line
/// numbers are 1-based and count every line of the file, the header included.
#[derive(Debug, thiserror::Error)]
pub enum WordVecError {
    /// The file could not be read.
    #[error("cannot read word vectors from {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file holds no vector at all (nothing, blank lines, or a header only).
    #[error("{origin}: no word vectors in the file")]
    Empty { origin: String },
    /// A line has a different number of values than the dimension (set by the
    /// header, or by the first vector line of a headerless GloVe file).
    #[error(
        "{origin}: line {line}: word '{word}' has {found} values, expected dimension {expected}"
    )]
    WrongDimension {
        origin: String,
        line: usize,
        word: String,
        expected: usize,
        found: usize,
    },
    /// A line holds a word and no value at all.
    #[error("{origin}: line {line}: word '{word}' has no values")]
    NoValues {
        origin: String,
        line: usize,
        word: String,
    },
    /// A line the reader has to parse is not UTF-8 text.
    #[error("{origin}: line {line}: not UTF-8 text")]
    NotUtf8 { origin: String, line: usize },
    /// A value on a line is not a finite decimal number.
    #[error("{origin}: line {line}: malformed number '{token}' for word '{word}'")]
    MalformedNumber {
        origin: String,
        line: usize,
        word: String,
        token: String,
    },
    /// A fastText header with a zero dimension: no vector can be read against it.
    #[error("{origin}: line 1: header declares dimension 0")]
    ZeroDimension { origin: String },
    /// The fastText header's word count differs from the number of vector lines.
    #[error("{origin}: header declares {declared} words but the file has {found} vector lines")]
    HeaderCountMismatch {
        origin: String,
        declared: usize,
        found: usize,
    },
    /// A word of a class name has no vector in the loaded file.
    #[error("{origin}: no vector for word '{word}' of class name '{class_name}'")]
    MissingWord {
        origin: String,
        class_name: String,
        word: String,
    },
    /// A class name with no letters or digits, so nothing to embed.
    #[error("class name '{class_name}' has no word to embed")]
    NoWords { class_name: String },
}

/// A table of word vectors of one dimension.
#[derive(Clone, Debug)]
pub struct WordVectors {
    /// Where the vectors came from (a path or the builtin file), for error messages.
    origin: String,
    dim: usize,
    /// Word -> row in `values`.
    rows: HashMap<String, usize>,
    /// [rows.len(), dim] row-major.
    values: Vec<f32>,
}

impl WordVectors {
    /// Parses GloVe or fastText `.vec` text, keeping every word (see [`VectorReader`]
    /// for the format). `origin` names the text in errors.
    pub fn parse(text: &str, origin: &str) -> Result<WordVectors, WordVecError> {
        let mut reader = VectorReader::new(origin, Keep::All);
        for line in text.split('\n') {
            reader.line(line.as_bytes())?;
        }
        reader.finish()
    }

    /// Reads a GloVe or fastText `.vec` file as a stream, keeping every word (see
    /// [`VectorReader`]). A large file is better read with
    /// [`WordVectors::load_category_words`], which keeps only the words it needs.
    pub fn load(path: &Path) -> Result<WordVectors, WordVecError> {
        read_file(path, Keep::All).map(|(vectors, _)| vectors)
    }

    /// Reads a GloVe or fastText `.vec` file of any size as a stream and keeps only
    /// the words of the class names ([`category_words`]), so memory does not grow
    /// with the file: a 2.5M-word fastText file costs one read buffer. Only the lines
    /// of those words are parsed and checked (another line's numbers are never
    /// read), and every line counts for the header's word count. Also returns the
    /// file's size and CRC-32, as read.
    pub fn load_category_words(path: &Path) -> Result<(WordVectors, SourceFile), WordVecError> {
        read_file(path, Keep::Words(category_words()))
    }

    /// The shipped GloVe 6B 50-d vectors of every class-name word. Fails only if
    /// the file compiled into the binary is corrupt (a test parses it).
    pub fn builtin() -> Result<WordVectors, WordVecError> {
        WordVectors::parse(BUILTIN_TEXT, BUILTIN_ORIGIN)
    }

    /// Vector dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of distinct words.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True when the table holds no word (never for a parsed table).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Where the vectors came from (a path, or the builtin file's name).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The vector of one word, exactly as spelled in the file. Shape `[dim]`.
    pub fn get(&self, word: &str) -> Option<&[f32]> {
        let row = *self.rows.get(word)?;
        self.values.get(row * self.dim..(row + 1) * self.dim)
    }

    /// Embeds a class name: splits it into words ([`split_class_name`]), looks each
    /// up in lower case and averages them. Shape `[dim]`.
    pub fn embed_name(&self, class_name: &str) -> Result<Vec<f32>, WordVecError> {
        let words = split_class_name(class_name);
        if words.is_empty() {
            return Err(WordVecError::NoWords {
                class_name: class_name.to_string(),
            });
        }
        let mut mean = vec![0.0f32; self.dim];
        for word in &words {
            let vector = self.get(word).ok_or_else(|| WordVecError::MissingWord {
                origin: self.origin.clone(),
                class_name: class_name.to_string(),
                word: word.clone(),
            })?;
            for (m, v) in mean.iter_mut().zip(vector) {
                *m += v;
            }
        }
        let scale = 1.0 / words.len() as f32;
        mean.iter_mut().for_each(|m| *m *= scale);
        Ok(mean)
    }

    /// The embedded names of the 53 target categories in graph-node order
    /// ([`Class::categories`]): row `i` is node `i`. [NUM_CATEGORIES, dim] row-major.
    pub fn category_table(&self) -> Result<Vec<f32>, WordVecError> {
        let mut table = Vec::with_capacity(NUM_CATEGORIES * self.dim);
        for class in Class::categories() {
            table.extend(self.embed_name(class.name())?);
        }
        Ok(table)
    }
}

/// Every word of the target categories' names ([`split_class_name`]): what a run
/// reads of a word-vector file.
pub fn category_words() -> HashSet<String> {
    Class::categories()
        .flat_map(|class| split_class_name(class.name()))
        .collect()
}

/// Splits a class name into lower-case words: a capital letter starts a word, and
/// anything but a letter or digit separates words (`CoffeeMachine` -> `coffee`,
/// `machine`; `watering_can` -> `watering`, `can`). The extraction script
/// (`scripts/extract_word_vectors.py`) uses the same rule.
pub fn split_class_name(name: &str) -> Vec<String> {
    let mut words: Vec<String> = Vec::new();
    let mut current = String::new();
    for ch in name.chars() {
        if !ch.is_alphanumeric() {
            if !current.is_empty() {
                words.push(std::mem::take(&mut current));
            }
            continue;
        }
        if ch.is_uppercase() && !current.is_empty() {
            words.push(std::mem::take(&mut current));
        }
        current.extend(ch.to_lowercase());
    }
    if !current.is_empty() {
        words.push(current);
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_follows_capitals_and_separators() {
        assert_eq!(split_class_name("CoffeeMachine"), ["coffee", "machine"]);
        assert_eq!(split_class_name("Mug"), ["mug"]);
        assert_eq!(split_class_name("watering_can"), ["watering", "can"]);
        assert_eq!(split_class_name("TV"), ["t", "v"]);
        assert!(split_class_name("--").is_empty());
    }

    #[test]
    fn category_words_are_the_split_class_names() {
        let words = category_words();
        assert!(words.contains("coffee") && words.contains("machine"));
        assert!(!words.contains("CoffeeMachine"));
        for class in Class::categories() {
            for word in split_class_name(class.name()) {
                assert!(words.contains(&word), "{word}");
            }
        }
    }
}

/// What the built-in vectors of the category names are (a world's `names`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NameVectors {
    /// The shipped GloVe 50-d vectors of the names' words ([`WordVectors::builtin`]).
    #[default]
    Glove,
    /// [`random_category_table`]: independent standard-normal vectors, so that a
    /// category's name says nothing about it or its relations (the anchor world).
    RandomGaussian,
}

/// Dimension of [`random_category_table`]'s vectors (the shipped GloVe's).
pub const RANDOM_NAME_DIM: usize = 50;
/// Seed of [`random_category_table`], fixed so every run of the anchor world reads the
/// same vectors.
pub const RANDOM_NAME_SEED: u64 = 0x6e61_6d65_7300_0001;

/// One independent N(0, 1) vector of [`RANDOM_NAME_DIM`] per target category, in
/// graph-node order, `[NUM_CATEGORIES, RANDOM_NAME_DIM]` row-major: SplitMix64 from
/// [`RANDOM_NAME_SEED`] into uniforms, Box-Muller into normals. Deterministic.
pub fn random_category_table() -> Vec<f32> {
    let mut state = RANDOM_NAME_SEED;
    let mut uniform = move || {
        state = crate::seeds::splitmix64(state);
        // 53 random bits into (0, 1].
        ((state >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    };
    (0..NUM_CATEGORIES * RANDOM_NAME_DIM)
        .map(|_| {
            let (u, v) = (uniform(), uniform());
            ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
        })
        .collect()
}
