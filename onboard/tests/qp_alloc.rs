//! The QP path allocates nothing: building the input from plan data,
//! solving cold and warm, and checking the result, under a global
//! allocator that counts (its own test binary, since it replaces the
//! allocator for the whole process).
#![allow(clippy::needless_range_loop)]
#![cfg(feature = "std")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use onboard::qp::check::{self, Candidate};
use onboard::qp::synthetic::Scenario;
use onboard::qp::{build_input, QpInput, QpSolver, Settings, Status};

struct Counting;

thread_local! {
    // Only the test's own thread counts: libtest's main thread may allocate
    // (output, timing) while the solve runs, which once failed this test.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; it only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn qp_build_and_solve_allocate_nothing() {
    // Setup (allowed to allocate): the synthetic plan and boxed storage.
    let sc = Scenario::reference();
    let views: Vec<_> = (0..sc.n_drones()).map(|k| sc.view(k)).collect();
    let mut solver = Box::new(QpSolver::new(Settings::default()).unwrap());
    let mut inp = Box::new(QpInput::empty());
    let mut statuses = [Status::Unsolved; 8];

    COUNTING.with(|c| c.set(true));
    for (k, view) in views.iter().enumerate() {
        build_input(view, &mut inp).unwrap();
        statuses[k] = solver.solve(&inp).unwrap();
        let s = solver.solution();
        let v = check::violations(
            &inp,
            Candidate {
                waypoints: &s.waypoints,
                speed_slack: &s.speed_slack,
                accel_slack: &s.accel_slack,
            },
        );
        assert!(v.max() <= 1e-4);
        statuses[4 + k] = solver.resolve(&inp).unwrap();
    }
    COUNTING.with(|c| c.set(false));

    assert!(
        statuses.iter().all(|s| *s == Status::Solved),
        "{statuses:?}"
    );
    assert_eq!(
        ALLOCATIONS.load(Ordering::SeqCst),
        0,
        "the QP path allocated"
    );
}

/// The in-flight re-solve too: the ADMM cold, warm after a shifted start,
/// and through `ResolvePath` (warm from the interior-point solution).
#[test]
fn admm_resolve_allocates_nothing() {
    use onboard::qp::{AdmmSolver, ResolvePath, Resolved};
    let sc = Scenario::reference();
    let view = sc.view(0);
    let mut ipm = Box::new(QpSolver::new(Settings::default()).unwrap());
    let mut admm = Box::new(AdmmSolver::with_default_settings());
    let mut fresh = Box::new(AdmmSolver::with_default_settings());
    let mut inp = Box::new(QpInput::empty());
    build_input(&view, &mut inp).unwrap();
    ipm.solve(&inp).unwrap();

    COUNTING.with(|c| c.set(true));
    let cold = admm.solve(&inp).unwrap();
    inp.start[0] += 0.2;
    let warm = admm.resolve(&inp).unwrap();
    let path = ResolvePath::DEFAULT.resolve(&inp, &mut ipm, &mut fresh);
    COUNTING.with(|c| c.set(false));

    assert_eq!((cold, warm), (Status::Solved, Status::Solved));
    assert_eq!(path, Ok(Resolved::Admm));
    assert_eq!(
        ALLOCATIONS.load(Ordering::SeqCst),
        0,
        "the re-solve allocated"
    );
}
