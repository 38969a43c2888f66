use pathvel::setup::{oracle_for, plan_for};
use pathvel::task::Task;
fn main() {
    for rel in std::env::args().skip(1) {
        let t = Task::from_file(&rel).unwrap();
        let o = oracle_for(&t).unwrap();
        let p = plan_for(&t).unwrap();
        println!("{rel}: oracle {:.4} s, plan {:.4} s", o.duration, p.duration);
    }
}
