//! Parse-only timing for bench/README.md: `cargo run --release -p qcar-syntax --example
//! parse_file FILE` prints the statement count, the errors and the parse time (the file's
//! reading excluded); run it under `/usr/bin/time -f "%M KB"` for the peak memory.

fn main() {
    let path = std::env::args().nth(1).expect("usage: parse_file FILE");
    let text = std::fs::read_to_string(&path).expect("a UTF-8 file");
    let start = std::time::Instant::now();
    let parsed = qcar_syntax::parse(&text, qcar_syntax::FileId::MAIN);
    let elapsed = start.elapsed();
    println!(
        "{} statements, {} errors, parsed in {:.3} s",
        parsed.file.stmts.len(),
        parsed.errors.len(),
        elapsed.as_secs_f64()
    );
    std::hint::black_box(parsed);
}
