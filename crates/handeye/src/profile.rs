//! Per-stage timing of a calibration, for the speed benchmark (issue 15). Off unless a caller
//! turns it on for its thread with [`profiled`]; otherwise a stage costs one thread-local read.

use std::cell::RefCell;
use std::time::{Duration, Instant};

thread_local! {
    static STAGES: RefCell<Option<Vec<(&'static str, Duration)>>> = const { RefCell::new(None) };
}

/// Runs `f`, and when profiling is on records its time under `name` (stages may nest: the time
/// of an inner stage is also part of the outer one's).
pub fn stage<T>(name: &'static str, f: impl FnOnce() -> T) -> T {
    if !STAGES.with(|s| s.borrow().is_some()) {
        return f();
    }
    let start = Instant::now();
    let out = f();
    let elapsed = start.elapsed();
    STAGES.with(|s| {
        if let Some(v) = s.borrow_mut().as_mut() {
            v.push((name, elapsed));
        }
    });
    out
}

/// Runs `f` with profiling on; returns its result and the time of every stage, summed per name
/// in the order the names first occurred.
pub fn profiled<T>(f: impl FnOnce() -> T) -> (T, Vec<(&'static str, Duration)>) {
    let previous = STAGES.with(|s| s.borrow_mut().replace(Vec::new()));
    let out = f();
    let recorded = STAGES.with(|s| std::mem::replace(&mut *s.borrow_mut(), previous)).unwrap_or_default();
    let mut summed: Vec<(&'static str, Duration)> = Vec::new();
    for (name, t) in recorded {
        match summed.iter_mut().find(|(n, _)| *n == name) {
            Some((_, total)) => *total += t,
            None => summed.push((name, t)),
        }
    }
    (out, summed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_are_recorded_only_when_profiling() {
        assert_eq!(stage("a", || 1), 1);
        let (out, stages) = profiled(|| {
            stage("a", || ());
            stage("b", || stage("a", || 2))
        });
        assert_eq!(out, 2);
        let names: Vec<&str> = stages.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["a", "b"]);
        // Off again afterwards.
        let (_, again) = profiled(|| ());
        assert!(again.is_empty());
    }
}
