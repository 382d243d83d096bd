//! No heap allocation per solve in steady state (dense paths): a counting global allocator,
//! per thread so the test harness does not interfere.

use optimiser::sampling::{Ranges, Sampler};
use optimiser::{Engine, Optimiser, SolverKind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn steady_state_solves_do_not_allocate() {
    let cfg = rover_config::LaunchConfig::default();
    let mut sampler = Sampler::new(11, Ranges::default());
    let mut ticker = Sampler::new(12, Ranges::default());
    let mut state = sampler.state();
    let states: Vec<_> = (0..500)
        .map(|_| {
            state = ticker.next_tick(&state, 0.5);
            state
        })
        .collect();
    for kind in [
        SolverKind::Equal,
        SolverKind::Paper,
        SolverKind::Exact,
        SolverKind::Exact3d,
    ] {
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, kind);
        let _ = opt.solve(&states[0]); // first call sets up the stored model
        let before = allocations();
        let mut dense = true;
        for s in &states {
            let sol = opt.solve(s);
            dense &= sol.engine != Engine::Clarabel;
        }
        let n = allocations() - before;
        println!("{kind:?}: {n} allocations over {} solves", states.len());
        if dense {
            assert_eq!(n, 0, "{kind:?} allocated");
        }
    }
}
