//! The hot path does not allocate (issue 11): a counting global allocator
//! around whole runs with an observer that takes no samples. Events and
//! control updates may allocate (their records); steps and flow
//! evaluations may not. Its own test binary, not a module of `tests/it`:
//! the global allocator counts every thread, and `it` runs its tests in
//! parallel.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use catland::scenario::Scenario;
use catland_runtime::sim::record::{Discard, Recorder};
use catland_runtime::sim::simulate::Method;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn load(name: &str, method: Method, step: f64, duration: f64) -> Scenario {
    let mut s = Scenario::load(Path::new(&format!("scenarios/{name}.ron"))).unwrap();
    s.config.method = method;
    s.config.step = step;
    s.config.duration = duration;
    s
}

/// (allocations, flow evaluations) of a run of `duration`.
fn count(name: &str, method: Method, step: f64, duration: f64) -> (usize, usize) {
    let mut s = load(name, method, step, duration);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let (summary, error) = s.run(&mut Discard);
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(error.is_none(), "{error:?}");
    (allocations, summary.flow_evaluations)
}

// One test in this binary: the counter is global.
#[test]
fn steps_and_flow_evaluations_do_not_allocate() {
    for (method, step, least) in [(Method::Rk4, 5e-5, 1000), (Method::Ark436, 1e-2, 20)] {
        for name in ["drop_rigid", "drop_deformable"] {
            // The fall before the first touchdown: steps, flow
            // evaluations, output samples and control updates, no event.
            let mut rec = Recorder::default();
            load(name, method, step, 1.0).run(&mut rec);
            let touchdown = rec
                .events
                .iter()
                .find(|e| e.kind == "touchdown")
                .expect("it lands")
                .t;
            let (a1, f1) = count(name, method, step, 0.4 * touchdown);
            let (a2, f2) = count(name, method, step, 0.8 * touchdown);
            assert!(f2 - f1 >= least, "{f1} → {f2}");
            // Output samples and control updates allocate their records
            // (one of each a millisecond, ~7 allocations per ms here); steps
            // and flow evaluations nothing.
            let ms = (0.4 * touchdown / 1e-3).ceil() as usize + 1;
            assert!(
                a2.saturating_sub(a1) <= 10 * ms,
                "{name} {method:?}: {} allocations for {} more flow evaluations over {ms} ms",
                a2 - a1,
                f2 - f1
            );
        }
    }
}
