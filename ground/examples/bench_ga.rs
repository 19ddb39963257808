//! The formation search benchmark: the seed's GA table (generations,
//! population, mutation rate, drones → time and configuration error),
//! measured against exact references. Single-threaded.
//!
//! `cargo run --release -p ground --example bench_ga`

fn main() {
    let rows = ground::formation::bench::ga_table();
    print!("{}", ground::formation::bench::render(&rows));
}
