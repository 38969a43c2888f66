//! After set-up, the dynamics and path evaluations used per control cycle allocate
//! nothing: a counting global allocator (per thread) proves it.

mod common;

use common::{model, MODELS};
use nalgebra::Vector3;
use pathvel::dynamics::{self, Workspace, Wrench};
use pathvel::path::{
    Curve, EndCondition, FrameNormal, JointPath, JointPoint, JointSpline, PathFrame, Piecewise, Sampled,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(|c| c.get());
    f();
    ALLOCATIONS.with(|c| c.get()) - before
}

#[test]
fn counting_allocator_sees_allocations() {
    // The check can fail: a Vec allocates.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1.0f64; 16]))) > 0);
}

#[test]
fn dynamics_allocate_nothing_after_workspace_creation() {
    for (name, _) in MODELS {
        let m = model(name);
        let n = m.n_dof();
        let mut ws = Workspace::new(&m);
        let q: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.3).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.2 - 0.05 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 0.3 * i as f64).collect();
        let tau: Vec<f64> = vec![1.0; n];
        let mut out = vec![0.0; n];
        let w = Wrench::force(Vector3::new(1.0, 2.0, 3.0));
        let count = allocations_in(|| {
            for _ in 0..10 {
                dynamics::forward_kinematics(&m, &mut ws, &q);
                std::hint::black_box(dynamics::tool_pose(&m, &mut ws, &q));
                std::hint::black_box(dynamics::tool_position(&m, &mut ws, &q));
                std::hint::black_box(dynamics::rnea(&m, &mut ws, &q, &qd, &qdd, Some(&w)));
                std::hint::black_box(dynamics::rnea(&m, &mut ws, &q, &qd, &qdd, None));
                std::hint::black_box(dynamics::bias(&m, &mut ws, &q, &qd));
                std::hint::black_box(dynamics::gravity(&m, &mut ws, &q));
                std::hint::black_box(dynamics::velocity_product(&m, &mut ws, &q, &qd, &qdd));
                dynamics::friction(&m, &qd, &mut out);
                std::hint::black_box(dynamics::crba(&m, &mut ws, &q));
                std::hint::black_box(dynamics::jacobian(&m, &mut ws, &q));
                std::hint::black_box(dynamics::jdot_qdot(&m, &mut ws, &q, &qd));
                std::hint::black_box(dynamics::tool_velocity(&m, &mut ws, &q, &qd));
                std::hint::black_box(dynamics::forward_dynamics(&m, &mut ws, &q, &qd, &tau, Some(&w)));
                std::hint::black_box(dynamics::kinetic_energy(&m, &mut ws, &q, &qd));
                std::hint::black_box(dynamics::potential_energy(&m, &mut ws, &q));
            }
        });
        assert_eq!(count, 0, "{name}: dynamics allocated {count} times");
    }
}

#[test]
fn path_evaluation_in_the_loop_allocates_nothing() {
    let knots = [0.0, 0.3, 0.6, 1.0];
    let wps = vec![vec![0.0, 0.1], vec![0.4, 0.5], vec![0.2, 0.9], vec![0.7, 1.1]];
    let sp = JointSpline::new(&knots, &wps, EndCondition::NotAKnot).unwrap();
    let mut p = JointPoint::zeros(2);
    let curves = [
        Curve::Piecewise(
            Piecewise::polyline(&[Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.3, 0.3, 0.0)], 0.05)
                .unwrap(),
        ),
        Curve::Sampled(
            Sampled::new(
                &[[0.0, 0.0], [0.1, 0.05], [0.2, 0.0], [0.3, 0.1]],
                Vector3::zeros(),
                Vector3::x(),
                Vector3::y(),
            )
            .unwrap(),
        ),
    ];
    let count = allocations_in(|| {
        for k in 0..100 {
            let s = k as f64 / 100.0;
            sp.eval(s, &mut p);
            for c in &curves {
                let pt = c.eval(s * c.length());
                std::hint::black_box(PathFrame::at(&pt, FrameNormal::InPlane(Vector3::z())));
            }
        }
    });
    assert_eq!(count, 0, "path evaluation allocated {count} times");
}

#[test]
fn closed_loop_cycle_allocates_nothing() {
    use pathvel::setup::Scenario;
    use pathvel::task::ControllerKind;
    for (rel, kind) in [
        ("models/tasks/wall_2link.toml", ControllerKind::Pvc),
        ("models/tasks/inadmissible_2link.toml", ControllerKind::Pvc),
        ("models/tasks/wall_2link.toml", ControllerKind::Mpc),
        ("models/tasks/inadmissible_2link.toml", ControllerKind::Mpc),
        ("models/tasks/polyline_panda.toml", ControllerKind::Nominal),
        // Robust: the controller and the robot side's computed-torque law, IK path included.
        ("models/tasks/inadmissible_2link.toml", ControllerKind::Robust),
        ("models/tasks/line_ur5.toml", ControllerKind::Robust),
        // Curved contact with friction, the orientation turning with the frame.
        ("models/tasks/surface_panda.toml", ControllerKind::Mpc),
        ("models/tasks/surface_ur5.toml", ControllerKind::Pvc),
        // Joint-space paths: the joint-space law and its tool-point reference.
        ("models/tasks/spline_ur5.toml", ControllerKind::Mpc),
        ("models/tasks/spline_vertical_2link.toml", ControllerKind::Robust),
    ] {
        let task = pathvel::task::Task::from_file(common::root().join(rel)).unwrap();
        let mut sc = Scenario::new(task, kind, None).unwrap();
        let mut stepper = common::Stepper::new(&sc);
        stepper.cycle(&mut sc);
        let count = allocations_in(|| {
            for _ in 1..300 {
                stepper.cycle(&mut sc);
            }
        });
        assert_eq!(count, 0, "{rel}: {count} allocations in 299 control cycles");
        assert!(sc.robot.sigma > 0.0, "{rel}: the loop ran");
    }
}

/// The MPC's variants: six and seven joints with breakpoint events, the zero-order
/// linearisation, OSQP as the QP engine, several SQP iterations, the prediction's sub-steps.
#[test]
fn mpc_variants_allocate_nothing() {
    use pathvel::mpc::{Linearization, QpSolver};
    use pathvel::setup::Scenario;
    use pathvel::task::ControllerKind;
    for (rel, lin, solver, sqp, substep) in [
        ("models/tasks/polyline_xyz_ur5.toml", Linearization::FirstOrder, QpSolver::Ipm, 1, None),
        ("models/tasks/polyline_xyz_panda.toml", Linearization::FirstOrder, QpSolver::Ipm, 1, None),
        ("models/tasks/inadmissible_2link.toml", Linearization::ZeroOrder, QpSolver::Ipm, 1, None),
        ("models/tasks/inadmissible_2link.toml", Linearization::FirstOrder, QpSolver::Osqp, 1, None),
        ("models/tasks/line_ur5.toml", Linearization::FirstOrder, QpSolver::Ipm, 3, None),
        ("models/tasks/surface_panda.toml", Linearization::FirstOrder, QpSolver::Ipm, 1, Some(0.005)),
    ] {
        let mut task = pathvel::task::Task::from_file(common::root().join(rel)).unwrap();
        task.raw.controller.linearization = Some(lin);
        task.raw.controller.qp_solver = Some(solver);
        task.raw.controller.max_sqp_iterations = Some(sqp);
        task.raw.controller.max_substep_s = substep;
        let mut sc = Scenario::new(task, ControllerKind::Mpc, None).unwrap();
        let mut stepper = common::Stepper::new(&sc);
        stepper.cycle(&mut sc);
        let count = allocations_in(|| {
            for _ in 1..200 {
                stepper.cycle(&mut sc);
            }
        });
        assert_eq!(
            count, 0,
            "{rel} ({lin:?}, {solver:?}, {sqp} SQP, sub-step {substep:?}): {count} allocations in 199 cycles"
        );
        assert!(sc.robot.sigma > 0.0, "{rel}: the loop ran");
    }
}
