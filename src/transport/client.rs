//! The simulator's side of the wire: a [`PathController`] that sends each measured state to
//! the service and waits for the command answering it (lock-step), so the embedded
//! simulator's closed loop ([`crate::sim::closed_loop::run`]) runs unchanged against a remote
//! pathvel.

use super::wire::{CommandMsg, ErrorMsg, StateMsg};
use crate::control::{Command, CycleStatus, PathController};
use crate::impedance::Measured;
use crate::pvc::Bounds;
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What arrives from the service.
enum Incoming {
    Command(CommandMsg),
    Error(ErrorMsg),
}

/// A remote controller over Zenoh, lock-step.
pub struct RemoteController {
    z: zenoh::Session,
    state_key: String,
    rx: Receiver<Incoming>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    seq: u64,
    force_dims: usize,
    timeout: Duration,
    brake: f64,
    plan: Vec<f64>,
    plan_dt: f64,
    /// Errors the service sent (kind: detail), for the run's report.
    pub errors: Vec<String>,
    /// Cycles without an answer in time.
    pub timeouts: u64,
}

impl RemoteController {
    /// Subscribes to the robot's commands and errors, puts the task and waits (up to
    /// `wait_ready`) until the service has a session for the robot.
    ///
    /// # Errors
    /// Zenoh errors, or when no session comes up in time (with the service's error, if any).
    pub fn connect(
        z: zenoh::Session,
        prefix: &str,
        robot: &str,
        task_toml: &str,
        force_dims: usize,
        brake: f64,
        wait_ready: Duration,
    ) -> Result<Self, String> {
        let (tx, rx) = channel();
        let base = format!("{prefix}/{robot}");
        let tx2 = tx.clone();
        let cmd = z
            .declare_subscriber(format!("{base}/command"))
            .callback(move |s| {
                if let Ok(c) = serde_json::from_slice::<CommandMsg>(&s.payload().to_bytes()) {
                    let _ = tx.send(Incoming::Command(c));
                }
            })
            .wait()
            .map_err(|e| format!("zenoh subscriber: {e}"))?;
        let err = z
            .declare_subscriber(format!("{base}/error"))
            .callback(move |s| {
                if let Ok(e) = serde_json::from_slice::<ErrorMsg>(&s.payload().to_bytes()) {
                    let _ = tx2.send(Incoming::Error(e));
                }
            })
            .wait()
            .map_err(|e| format!("zenoh subscriber: {e}"))?;
        let alive = format!("{prefix}/alive/{robot}");
        // Put the task, then wait for the session's liveliness token (a rejected task is
        // answered on the error key).
        z.put(format!("{base}/task"), task_toml.to_string()).wait().map_err(|e| format!("zenoh put: {e}"))?;
        let start = Instant::now();
        loop {
            let replies = z.liveliness().get(&alive).wait().map_err(|e| format!("zenoh liveliness: {e}"))?;
            let mut up = false;
            while let Ok(r) = replies.recv_timeout(Duration::from_millis(200)) {
                if let Some(_reply) = r {
                    up = true;
                } else {
                    break;
                }
            }
            // A task error arrives on the error key.
            while let Ok(m) = rx.try_recv() {
                if let Incoming::Error(e) = m {
                    if e.kind == "invalid_task" {
                        return Err(format!("the service rejected the task: {}", e.detail));
                    }
                }
            }
            if up {
                break;
            }
            if start.elapsed() > wait_ready {
                return Err(format!(
                    "no pathvel session for \"{robot}\" after {:.1} s (is `pathvel serve` running?)",
                    wait_ready.as_secs_f64()
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(Self {
            z,
            state_key: format!("{base}/state"),
            rx,
            _subs: vec![cmd, err],
            seq: 0,
            force_dims,
            timeout: Duration::from_secs(2),
            brake,
            plan: Vec::new(),
            plan_dt: 0.0,
            errors: Vec::new(),
            timeouts: 0,
        })
    }
}

impl PathController for RemoteController {
    fn name(&self) -> &str {
        "remote"
    }

    fn step(&mut self, t: f64, m: &Measured, out: &mut Command) {
        self.seq += 1;
        let force = m.force.as_slice()[..self.force_dims].to_vec();
        let msg = StateMsg {
            seq: self.seq,
            t,
            sigma: m.sigma,
            sigma_dot: m.sigma_d,
            q: m.q.to_vec(),
            q_dot: m.qd.to_vec(),
            force,
        };
        let payload = serde_json::to_string(&msg).unwrap_or_default();
        let _ = self.z.put(&self.state_key, payload).wait();
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(Incoming::Command(c)) if c.seq == self.seq => {
                    *out = Command {
                        sigma_dd: c.sigma_ddot,
                        nominal: c.sigma_ddot,
                        bounds: Bounds {
                            lo: c.bounds[0].unwrap_or(f64::NEG_INFINITY),
                            hi: c.bounds[1].unwrap_or(f64::INFINITY),
                            admissible: c.status != "inadmissible",
                        },
                        status: status_of(&c.status),
                        predicted_inadmissible: c.predicted_inadmissible,
                    };
                    self.plan = c.plan;
                    self.plan_dt = c.plan_dt;
                    return;
                }
                Ok(Incoming::Error(e)) if e.seq == Some(self.seq) => {
                    self.errors.push(format!("{}: {}", e.kind, e.detail));
                    // A fallback command may follow for this seq; keep waiting for it briefly.
                }
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    self.timeouts += 1;
                    *out = Command {
                        sigma_dd: if m.sigma_d > 0.0 { -self.brake } else { 0.0 },
                        status: CycleStatus::Fallback,
                        ..Command::default()
                    };
                    return;
                }
            }
        }
    }

    fn plan(&self) -> (&[f64], f64) {
        (&self.plan, self.plan_dt)
    }
}

fn status_of(s: &str) -> CycleStatus {
    match s {
        "limited" => CycleStatus::Limited,
        "inadmissible" => CycleStatus::Inadmissible,
        "fallback" => CycleStatus::Fallback,
        "finished" => CycleStatus::Finished,
        _ => CycleStatus::Ok,
    }
}
