//! Word-vector loader tests: both text formats, name averaging, the shipped file
//! against the catalog, and every error path with a message that names the problem.

use sim::catalog::{CLASSES, NUM_CATEGORIES};
use sim::wordvec::{BUILTIN_DIM, WordVecError, WordVectors, split_class_name};
use sim::{Class, catalog::names};

const GLOVE: &str = "coffee 1.0 2.0 3.0\nmachine 3.0 0.0 -1.0\nmug 0.5 0.25 -0.125\n";
const FASTTEXT: &str = "3 3\ncoffee 1.0 2.0 3.0 \nmachine 3.0 0.0 -1.0 \nmug 0.5 0.25 -0.125 \n";

#[test]
fn glove_text_parses_without_header() {
    let vectors = WordVectors::parse(GLOVE, "glove.txt").unwrap();
    assert_eq!(vectors.dim(), 3);
    assert_eq!(vectors.len(), 3);
    assert_eq!(vectors.get("mug"), Some(&[0.5, 0.25, -0.125][..]));
    assert_eq!(vectors.get("coffee"), Some(&[1.0, 2.0, 3.0][..]));
    assert_eq!(vectors.get("tea"), None);
}

#[test]
fn fasttext_header_is_detected_and_not_a_word() {
    let vectors = WordVectors::parse(FASTTEXT, "wiki.vec").unwrap();
    assert_eq!(vectors.dim(), 3);
    assert_eq!(vectors.len(), 3);
    assert_eq!(vectors.get("3"), None, "the header must not become a word");
    assert_eq!(vectors.get("machine"), Some(&[3.0, 0.0, -1.0][..]));
}

#[test]
fn multi_word_names_average_their_words() {
    let vectors = WordVectors::parse(GLOVE, "glove.txt").unwrap();
    let embedded = vectors.embed_name("CoffeeMachine").unwrap();
    // Hand average of coffee [1, 2, 3] and machine [3, 0, -1].
    assert_eq!(embedded, vec![2.0, 1.0, 1.0]);
    assert_eq!(vectors.embed_name("Mug").unwrap(), vec![0.5, 0.25, -0.125]);
}

#[test]
fn shipped_file_embeds_every_class_in_graph_order() {
    let vectors = WordVectors::builtin().unwrap();
    assert_eq!(vectors.dim(), BUILTIN_DIM);
    for info in &CLASSES {
        let embedded = vectors.embed_name(info.name).unwrap();
        assert_eq!(embedded.len(), BUILTIN_DIM);
        assert!(
            embedded.iter().any(|v| *v != 0.0),
            "{} embeds to zeros",
            info.name
        );
    }
    let table = vectors.category_table().unwrap();
    assert_eq!(table.len(), NUM_CATEGORIES * BUILTIN_DIM);
    let row = |class: Class| &table[class.index() * BUILTIN_DIM..(class.index() + 1) * BUILTIN_DIM];
    assert_eq!(
        row(names::CoffeeMachine),
        vectors.embed_name("CoffeeMachine").unwrap()
    );
    assert_eq!(row(names::Towel), vectors.get("towel").unwrap());
    assert_ne!(row(names::Mug), row(names::Apple));
}

#[test]
fn shipped_file_holds_exactly_the_class_name_words() {
    // The extraction script parses the catalog; this checks its output still
    // matches the catalog (no missing word, nothing extra), sorted, GloVe format.
    let text = include_str!("../../data/glove.6B.50d.categories.txt");
    let words: Vec<&str> = text.lines().map(|l| l.split(' ').next().unwrap()).collect();
    let mut expected: Vec<String> = CLASSES
        .iter()
        .flat_map(|c| split_class_name(c.name))
        .collect();
    expected.sort();
    expected.dedup();
    assert_eq!(words, expected);
    for line in text.lines() {
        assert_eq!(line.split(' ').count(), BUILTIN_DIM + 1, "line: {line}");
    }
}

#[test]
fn glove_vectors_carry_meaning() {
    // Real GloVe, not noise: a mug is closer to a cup-like kitchen word than to a bed.
    let vectors = WordVectors::builtin().unwrap();
    let cosine = |a: &str, b: &str| {
        let (x, y) = (vectors.get(a).unwrap(), vectors.get(b).unwrap());
        let dot: f32 = x.iter().zip(y).map(|(p, q)| p * q).sum();
        let norm = |v: &[f32]| v.iter().map(|p| p * p).sum::<f32>().sqrt();
        dot / (norm(x) * norm(y))
    };
    assert!(cosine("apple", "tomato") > cosine("apple", "towel"));
    assert!(cosine("pen", "pencil") > cosine("pen", "fridge"));
}

/// Parses `text` expecting failure and checks the message mentions every fragment.
fn check_error(text: &str, fragments: &[&str]) -> WordVecError {
    let error = WordVectors::parse(text, "vectors.txt").expect_err("parse should fail");
    let message = error.to_string();
    for fragment in fragments {
        assert!(message.contains(fragment), "'{message}' lacks '{fragment}'");
    }
    error
}

#[test]
fn wrong_dimension_names_the_line() {
    let error = check_error(
        "coffee 1 2 3\nmug 1 2\n",
        &["vectors.txt", "line 2", "mug", "2 values", "dimension 3"],
    );
    assert!(matches!(
        error,
        WordVecError::WrongDimension { line: 2, .. }
    ));
    // With a header the header fixes the dimension, even for the first vector.
    let error = check_error("1 4\nmug 1 2 3\n", &["line 2", "dimension 4"]);
    assert!(matches!(
        error,
        WordVecError::WrongDimension {
            expected: 4,
            found: 3,
            ..
        }
    ));
}

#[test]
fn malformed_number_names_line_and_token() {
    let error = check_error("coffee 1 2 3\n\nmug 1 x2 3\n", &["line 3", "'x2'", "mug"]);
    assert!(matches!(
        error,
        WordVecError::MalformedNumber { line: 3, .. }
    ));
    check_error("mug 1 NaN 3\n", &["line 1", "'NaN'"]);
}

#[test]
fn a_word_without_values_is_rejected() {
    let error = check_error("mug\n", &["line 1", "'mug' has no values"]);
    assert!(matches!(error, WordVecError::NoValues { line: 1, .. }));
    check_error("coffee 1 2\nmug\n", &["line 2", "'mug'"]);
}

#[test]
fn header_count_mismatch_is_reported() {
    let error = check_error(
        "5 3\ncoffee 1 2 3\nmug 1 2 3\n",
        &["declares 5", "2 vector lines"],
    );
    assert!(matches!(
        error,
        WordVecError::HeaderCountMismatch {
            declared: 5,
            found: 2,
            ..
        }
    ));
    check_error("1 0\n", &["dimension 0"]);
}

#[test]
fn empty_files_are_rejected() {
    assert!(matches!(
        check_error("", &["no word vectors"]),
        WordVecError::Empty { .. }
    ));
    assert!(matches!(
        check_error("\n  \n", &["vectors.txt"]),
        WordVecError::Empty { .. }
    ));
    assert!(matches!(
        check_error("0 50\n", &["no word vectors"]),
        WordVecError::Empty { .. }
    ));
}

#[test]
fn missing_word_names_class_and_word() {
    let vectors = WordVectors::parse(GLOVE, "glove.txt").unwrap();
    let error = vectors.embed_name("CoffeeTable").unwrap_err();
    let message = error.to_string();
    assert!(matches!(error, WordVecError::MissingWord { .. }));
    for fragment in ["glove.txt", "'table'", "'CoffeeTable'"] {
        assert!(message.contains(fragment), "'{message}' lacks '{fragment}'");
    }
    // The category table needs every category: this three-word file cannot make it.
    assert!(matches!(
        vectors.category_table(),
        Err(WordVecError::MissingWord { .. })
    ));
    assert!(matches!(
        vectors.embed_name("__"),
        Err(WordVecError::NoWords { .. })
    ));
}

#[test]
fn load_reads_a_file_and_names_a_missing_one() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let path = dir.join("small.vec");
    std::fs::write(&path, FASTTEXT).unwrap();
    let vectors = WordVectors::load(&path).unwrap();
    assert_eq!(vectors.get("coffee"), Some(&[1.0, 2.0, 3.0][..]));
    assert_eq!(vectors.origin(), path.display().to_string());

    let missing = dir.join("absent.vec");
    let error = WordVectors::load(&missing).unwrap_err();
    assert!(matches!(error, WordVecError::Io { .. }));
    assert!(error.to_string().contains("absent.vec"), "{error}");

    std::fs::write(&path, "mug 1 2\nbed 1\n").unwrap();
    let error = WordVectors::load(&path).unwrap_err();
    assert!(error.to_string().contains("small.vec: line 2"), "{error}");
}

/// Every category word with a distinct 3-d vector, in a fastText file with a header
/// (or a GloVe one without), among `extra` other lines.
fn category_file(header: bool, extra: &[&str]) -> String {
    let mut words: Vec<String> = sim::wordvec::category_words().into_iter().collect();
    words.sort();
    let mut lines: Vec<String> = extra.iter().map(|line| line.to_string()).collect();
    for (i, word) in words.iter().enumerate() {
        lines.push(format!("{word} {} 0.5 -0.25", i as f32 * 0.125));
    }
    let mut text = String::new();
    if header {
        text.push_str(&format!("{} 3\n", lines.len()));
    }
    for line in lines {
        text.push_str(&line);
        text.push('\n');
    }
    text
}

#[test]
fn category_words_stream_from_a_file_and_nothing_else_is_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("big.vec");
    // glove.840B-style lines: words with spaces, one that starts like a category word,
    // and a line of other words whose numbers are never read.
    let text = category_file(
        false,
        &[
            ". . . 1 2 3",
            "mug holder 9 9 9",
            "at name@domain.com 4 5 6",
            "zebra 1 2 not-a-number",
        ],
    );
    std::fs::write(&path, &text).unwrap();
    let (vectors, source) = WordVectors::load_category_words(&path).unwrap();
    assert_eq!(vectors.dim(), 3);
    assert_eq!(vectors.len(), sim::wordvec::category_words().len());
    assert_eq!(vectors.get("mug holder"), None);
    assert_eq!(vectors.get(". . ."), None);
    assert_eq!(vectors.get("mug").map(|v| v[1]), Some(0.5));
    assert_eq!(source.bytes, text.len() as u64);
    // CRC-32 of the bytes (IEEE), as any crc32 tool computes it.
    assert_eq!(source.crc32, crc32(text.as_bytes()));
    // The whole-file reader keeps the words with spaces, and reads every number.
    let error = WordVectors::load(&path).unwrap_err();
    assert!(
        matches!(error, WordVecError::MalformedNumber { line: 4, .. }),
        "{error}"
    );
    std::fs::write(
        &path,
        category_file(false, &[". . . 1 2 3", "mug holder 9 9 9"]),
    )
    .unwrap();
    let all = WordVectors::load(&path).unwrap();
    assert_eq!(all.get(". . ."), Some(&[1.0, 2.0, 3.0][..]));
    assert_eq!(all.get("mug holder"), Some(&[9.0, 9.0, 9.0][..]));
    // The category table is the same either way.
    let (kept, _) = WordVectors::load_category_words(&path).unwrap();
    assert_eq!(
        kept.category_table().unwrap(),
        all.category_table().unwrap()
    );

    // With a header, a category word's line with too many values is refused.
    std::fs::write(&path, category_file(true, &["mug 1 2 3 4"])).unwrap();
    let error = WordVectors::load_category_words(&path).unwrap_err();
    assert!(
        matches!(
            error,
            WordVecError::WrongDimension {
                line: 2,
                expected: 3,
                found: 4,
                ..
            }
        ),
        "{error}"
    );
}

/// Bitwise CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): the reference the
/// reader's SIMD checksum must agree with.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for byte in bytes {
        crc ^= u32::from(*byte);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}
