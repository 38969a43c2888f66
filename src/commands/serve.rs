//! `pathvel serve`: the Zenoh service, with tasks preloaded from files.

use crate::task::Task;
use crate::transport::service::{open, Endpoints, Service, ServiceOptions};

/// What `pathvel serve` does.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Tasks to serve from the start: `FILE` or `FILE=ROBOT` (robot id default: the task name).
    pub tasks: Vec<String>,
    /// Zenoh endpoints and configuration.
    pub endpoints: Endpoints,
    /// Key prefix.
    pub prefix: String,
    /// Bounds, policies and the model store of remote tasks.
    pub service: ServiceOptions,
}

/// Starts the service and preloads the tasks; returns it running.
///
/// # Errors
/// Zenoh failures and invalid preloaded tasks.
pub fn serve_command(o: &ServeOptions) -> Result<Service, String> {
    let z = open(&o.endpoints)?;
    let service = Service::start_with(z, &o.prefix, o.service.clone())?;
    for spec in &o.tasks {
        let (file, robot) = match spec.split_once('=') {
            Some((f, r)) => (f.to_string(), Some(r.to_string())),
            None => (spec.clone(), None),
        };
        let task = Task::from_file(&file).map_err(|e| e.to_string())?;
        let robot = robot.unwrap_or_else(|| task.name.clone());
        service.add(&robot, task)?;
    }
    Ok(service)
}
