//! Print the RT environment check, what `apply` achieves here, and a short timer run:
//! `cargo run -p rt --example rt_check`.

fn main() {
    print!("{}", rt::rt_check().render());

    let applied = rt::apply(&rt::RtRequest {
        core: Some(0),
        priority: Some(80),
        mlockall: true,
        prefault_stack_kib: 256,
    });
    println!("\napplied: {applied:?}");

    let mut timer = rt::PeriodicTimer::new(1_000_000, rt::OverrunPolicy::Skip);
    let mut hist = match rt::LatencyHistogram::new("wake-up", 10_000_000) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("{e}");
            return;
        }
    };
    for _ in 0..1000 {
        hist.record(timer.wait().wakeup_latency_ns);
    }
    let p = hist.summary_us();
    println!("\n{}", rt::render_table(&[("1 kHz wake-up", &p)]));
    println!("missed: {}", timer.missed_total());
}
