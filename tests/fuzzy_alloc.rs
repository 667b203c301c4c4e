//! Inference never allocates once the scratch exists (every defuzzifier,
//! aggregation and rule path), checked with a counting global allocator.

#[path = "fuzzy/common.rs"]
mod fuzzy_common;
use fuzzy_common::*;
use itire::estimator::fuzzy::{self, Defuzz, Engine, SNorm, TNorm, random_rows};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn eval_does_not_allocate() {
    let learned = learn(&uniform_rows(5000, 1), [7, 5, 5, 5], 9).engine;
    let mut engines: Vec<Engine> = Vec::new();
    for d in [Defuzz::Exact, Defuzz::Midpoint(100), Defuzz::MATLAB] {
        engines.push(learned.with_defuzz(d).unwrap());
        engines.push(Engine::new_reference(learned.def().clone()).unwrap().with_defuzz(d).unwrap());
        let mut def = learned.def().clone();
        def.implication = TNorm::Prod;
        def.outputs[0].aggregation = SNorm::Probor;
        def.set_defuzz(d);
        engines.push(Engine::new(def).unwrap());
    }
    for name in ["shower", "tank", "tipper", "mam22"] {
        engines.push(fuzzy::load(&shared_data(&format!("fuzzylite-examples/{name}.fis"))).unwrap());
    }
    for e in &engines {
        let rows = random_rows(e, 2000, 5);
        let mut s = e.scratch();
        let mut out = vec![0.0; e.n_outputs()];
        let before = ALLOCS.load(Ordering::Relaxed);
        for r in &rows {
            e.eval(r, &mut s, &mut out);
        }
        let n = ALLOCS.load(Ordering::Relaxed) - before;
        assert_eq!(
            n,
            0,
            "{} ({:?}, {:?}, table {}): {n} allocations in 2000 inferences",
            e.def().name,
            e.def().outputs[0].defuzz,
            e.def().outputs[0].aggregation,
            e.is_table_indexed()
        );
    }
}
