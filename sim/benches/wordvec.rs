//! The word-vector reader against one plain sequential read of the same file, in one
//! run, alternating: `cargo bench -p sim --bench wordvec -- FILE [REPEATS]`
//! (scripts/bench_word_vectors.sh makes FILE, a 1.13 GB fastText file, and runs it).
//!
//! The plain read is what `cat FILE > /dev/null` does: read(2) into a 128 KiB buffer
//! until the end, nothing else. The reader's is `WordVectors::load_category_words`:
//! the same bytes, their CRC-32, every line found, the class names' words parsed.
//! Both read from the page cache (a warm-up read comes first), so the ratio is the
//! reader's own cost, not the disk's.

use sim::wordvec::WordVectors;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn plain_read(path: &Path) -> std::io::Result<u64> {
    let mut file = std::fs::File::open(path)?;
    let mut buffer = vec![0u8; 128 << 10];
    let mut total = 0u64;
    loop {
        match file.read(&mut buffer)? {
            0 => return Ok(total),
            read => total += read as u64,
        }
    }
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; the first other argument is the file.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let Some(path) = args.first().map(PathBuf::from) else {
        eprintln!("usage: cargo bench -p sim --bench wordvec -- FILE [REPEATS]");
        eprintln!("(no file given: nothing measured; scripts/bench_word_vectors.sh makes one)");
        return;
    };
    let repeats: usize = args.get(1).and_then(|r| r.parse().ok()).unwrap_or(5);
    let bytes = match plain_read(&path) {
        Ok(bytes) => bytes,
        Err(error) => {
            eprintln!("cannot read {}: {error}", path.display());
            std::process::exit(1);
        }
    };
    let (mut plain, mut reader) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        let start = Instant::now();
        plain_read(&path).expect("read above");
        plain.push(start.elapsed().as_secs_f64());
        let start = Instant::now();
        let (vectors, source) = match WordVectors::load_category_words(&path) {
            Ok(read) => read,
            Err(error) => {
                eprintln!("{error}");
                std::process::exit(1);
            }
        };
        reader.push(start.elapsed().as_secs_f64());
        assert_eq!(source.bytes, bytes);
        std::hint::black_box(vectors);
    }
    let samples = |values: &[f64]| {
        values
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("plain read samples (s): {}", samples(&plain));
    println!("load_category_words samples (s): {}", samples(&reader));
    let (plain, reader) = (median(plain), median(reader));
    println!(
        "{}: {:.2} GB; medians of {repeats}, alternating: plain read {:.3} s ({:.1} GB/s), \
         load_category_words {:.3} s = {:.2}x the plain read",
        path.display(),
        bytes as f64 / 1e9,
        plain,
        bytes as f64 / 1e9 / plain,
        reader,
        reader / plain
    );
}
