fn main() {
    let (s, p) = itire::sensor::bench_throughput(40.0);
    println!("{:.1} M samples/s {p:.0} passages/s", s / 1e6);
}
