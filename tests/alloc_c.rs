//! The MPC cycle allocates nothing at the C level either: this test binary interposes the C
//! allocator (`malloc`, `calloc`, `realloc`, `posix_memalign`, `aligned_alloc` forward to
//! glibc's `__libc_*`), so OSQP's allocations are counted together with Rust's (Rust's
//! `System` allocator calls them too). Linux/glibc only.

#![cfg(all(target_os = "linux", target_env = "gnu"))]

mod common;

use pathvel::setup::Scenario;
use pathvel::task::ControllerKind;
use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static COUNTING: AtomicBool = AtomicBool::new(false);
static CALLS: AtomicUsize = AtomicUsize::new(0);

extern "C" {
    fn __libc_malloc(size: usize) -> *mut c_void;
    fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
    fn __libc_realloc(p: *mut c_void, size: usize) -> *mut c_void;
    fn __libc_memalign(align: usize, size: usize) -> *mut c_void;
}

fn count() {
    if COUNTING.load(Ordering::Relaxed) {
        CALLS.fetch_add(1, Ordering::Relaxed);
    }
}

/// # Safety
/// The C allocator's contract.
#[no_mangle]
pub unsafe extern "C" fn malloc(size: usize) -> *mut c_void {
    count();
    unsafe { __libc_malloc(size) }
}

/// # Safety
/// The C allocator's contract.
#[no_mangle]
pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    count();
    unsafe { __libc_calloc(n, size) }
}

/// # Safety
/// The C allocator's contract.
#[no_mangle]
pub unsafe extern "C" fn realloc(p: *mut c_void, size: usize) -> *mut c_void {
    count();
    unsafe { __libc_realloc(p, size) }
}

/// # Safety
/// The C allocator's contract.
#[no_mangle]
pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, size: usize) -> i32 {
    count();
    let p = unsafe { __libc_memalign(align, size) };
    if p.is_null() {
        return 12; // ENOMEM
    }
    unsafe { *out = p };
    0
}

/// # Safety
/// The C allocator's contract.
#[no_mangle]
pub unsafe extern "C" fn aligned_alloc(align: usize, size: usize) -> *mut c_void {
    count();
    unsafe { __libc_memalign(align, size) }
}

#[test]
fn mpc_cycle_calls_no_c_allocator() {
    // The interposition works: a Rust allocation reaches our malloc.
    COUNTING.store(true, Ordering::SeqCst);
    let v: Vec<u8> = Vec::with_capacity(4096);
    COUNTING.store(false, Ordering::SeqCst);
    std::hint::black_box(&v);
    assert!(CALLS.load(Ordering::SeqCst) >= 1, "the malloc interposition is not in effect");
    // … and so does OSQP's C code: its set-up allocates its workspace piece by piece.
    let p = osqp::CscMatrix::from(&[[2.0, 0.0], [0.0, 2.0]]).into_upper_tri();
    let a = osqp::CscMatrix::from(&[[1.0, 1.0]]);
    CALLS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let problem = osqp::Problem::new(p, &[-1.0, -1.0], a, &[-1.0], &[1.0], &osqp::Settings::default().verbose(false));
    COUNTING.store(false, Ordering::SeqCst);
    assert!(problem.is_ok());
    let setup_calls = CALLS.load(Ordering::SeqCst);
    assert!(setup_calls >= 20, "OSQP's set-up made only {setup_calls} counted allocator calls");
    for rel in ["models/tasks/wall_2link.toml", "models/tasks/inadmissible_2link.toml", "models/tasks/line_ur5.toml"] {
        let task = pathvel::task::Task::from_file(common::root().join(rel)).unwrap();
        let mut sc = Scenario::new(task, ControllerKind::Mpc, None).unwrap();
        let mut stepper = common::Stepper::new(&sc);
        stepper.cycle(&mut sc);
        CALLS.store(0, Ordering::SeqCst);
        COUNTING.store(true, Ordering::SeqCst);
        for _ in 1..200 {
            stepper.cycle(&mut sc);
        }
        COUNTING.store(false, Ordering::SeqCst);
        let calls = CALLS.load(Ordering::SeqCst);
        assert_eq!(calls, 0, "{rel}: {calls} C allocator calls in 199 MPC cycles (OSQP included)");
        assert!(sc.robot.sigma > 0.0, "{rel}: the loop ran");
    }
}
