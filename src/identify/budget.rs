//! A fit's budget: a wall-clock deadline and a stop flag that the iterative loops look at.
//!
//! A fit is many optimiser runs (a delay grid, several structures, a noise-model refit). Rather
//! than threading a deadline through each of them, the caller runs the whole fit [`within`] a
//! [`Budget`] on its thread, and every Levenberg–Marquardt iteration asks [`spent`] first: once
//! the deadline has passed, each loop returns at once with the best point it had and status
//! [`FitStatus::TimeLimit`](super::FitStatus::TimeLimit), and [`within`] tells the caller, so
//! the result can say that its numbers are the best so far, not a converged answer. (Each of
//! the fit's remaining optimiser runs then costs one evaluation and its Jacobian, not its
//! iterations.)
//!
//! The stop flag is for work nobody will read: the server raises it when the request's client
//! has gone or its own timeout has answered. Then there is no result to finish, and the fit is
//! abandoned at the next iteration: [`spent`] unwinds the thread (with
//! [`std::panic::resume_unwind`], so no panic message is printed) to [`within`], which returns
//! [`Abandoned`] at once and frees the thread.
//!
//! Without a budget (the library used directly, the command line) nothing is ever spent.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long a fit may run, and a flag that stops it early.
#[derive(Debug, Clone, Default)]
pub struct Budget {
    deadline: Option<Instant>,
    limit: Option<Duration>,
    stop: Option<Arc<AtomicBool>>,
}

impl Budget {
    /// A budget of `limit` from now.
    pub fn of(limit: Duration) -> Self {
        Self {
            deadline: Instant::now().checked_add(limit),
            limit: Some(limit),
            stop: None,
        }
    }

    /// The same budget, also spent as soon as `stop` is raised.
    pub fn with_stop(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = Some(stop);
        self
    }

    fn check(&self) -> Option<Spent> {
        if let Some(stop) = &self.stop {
            if stop.load(Ordering::Relaxed) {
                return Some(Spent::Stopped);
            }
        }
        match (self.deadline, self.limit) {
            (Some(d), Some(limit)) if Instant::now() >= d => Some(Spent::Time(limit)),
            _ => None,
        }
    }
}

/// Why a budget ran out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spent {
    /// Its time limit passed.
    Time(Duration),
    /// Its stop flag was raised.
    Stopped,
}

impl std::fmt::Display for Spent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Spent::Time(limit) => write!(
                f,
                "the fit reached its time limit of {} s before it had converged",
                limit.as_secs_f64()
            ),
            Spent::Stopped => f.write_str("the fit was stopped before it had converged"),
        }
    }
}

thread_local! {
    static CURRENT: Cell<Option<Budget>> = const { Cell::new(None) };
    static SPENT: Cell<Option<Spent>> = const { Cell::new(None) };
}

/// Work given up by its stop flag before it finished (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Abandoned;

impl std::fmt::Display for Abandoned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the computation was abandoned: nobody waits for its result")
    }
}

/// Runs `work` on this thread under `budget`: the value, and why the budget ran out if it did
/// while `work` ran; [`Abandoned`] if its stop flag ended it. Budgets do not nest: the inner
/// one replaces the outer for its duration. Any other panic in `work` goes on unwinding.
pub fn within<T>(
    budget: Budget,
    work: impl FnOnce() -> T,
) -> Result<(T, Option<Spent>), Abandoned> {
    /// Restores the thread's previous budget even if `work` unwinds.
    struct Restore(Option<Budget>, Option<Spent>);
    impl Drop for Restore {
        fn drop(&mut self) {
            CURRENT.with(|c| c.set(self.0.take()));
            SPENT.with(|s| s.set(self.1.take()));
        }
    }
    let outer = CURRENT.with(|c| c.replace(Some(budget)));
    let outer_spent = SPENT.with(|s| s.replace(None));
    let _restore = Restore(outer, outer_spent);
    let value = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)) {
        Ok(value) => value,
        Err(payload) if payload.is::<Abandoned>() => return Err(Abandoned),
        Err(payload) => std::panic::resume_unwind(payload),
    };
    let spent = SPENT.with(|s| s.get());
    Ok((value, spent))
}

/// Whether this thread's budget has run out (always `false` without one). Loops call it once
/// per iteration; the first time it is true is recorded for [`within`] to report. When the
/// stop flag is raised it does not return: the work unwinds to [`within`].
pub fn spent() -> bool {
    let now = CURRENT.with(|c| {
        let budget = c.take();
        let spent = budget.as_ref().and_then(Budget::check);
        c.set(budget);
        spent
    });
    match now {
        Some(Spent::Stopped) => std::panic::resume_unwind(Box::new(Abandoned)),
        Some(why) if SPENT.with(|s| s.get()).is_none() => SPENT.with(|s| s.set(Some(why))),
        _ => {}
    }
    now.is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_is_spent_without_a_budget() {
        assert!(!spent());
    }

    #[test]
    fn a_passed_deadline_is_spent_and_reported_once_inside() {
        let (v, why) = within(Budget::of(Duration::ZERO), || (spent(), spent())).expect("ends");
        assert_eq!(v, (true, true));
        assert_eq!(why, Some(Spent::Time(Duration::ZERO)));
        assert!(!spent(), "the budget ends with its work");
    }

    #[test]
    fn a_raised_flag_abandons_the_work_and_an_unspent_budget_says_nothing() {
        let flag = Arc::new(AtomicBool::new(false));
        let budget = Budget::of(Duration::from_secs(3600)).with_stop(flag.clone());
        let (_, why) = within(budget.clone(), || assert!(!spent())).expect("ends");
        assert_eq!(why, None);
        flag.store(true, Ordering::Relaxed);
        let mut after = false;
        let got = within(budget, || {
            spent();
            after = true;
        });
        assert_eq!(got, Err(Abandoned));
        assert!(!after, "nothing runs after the check");
        assert!(!spent(), "and the thread is free of the budget");
    }

    #[test]
    fn other_panics_go_on_unwinding() {
        let got = std::panic::catch_unwind(|| {
            let _ = within(Budget::default(), || panic!("a bug"));
        });
        let payload = got.expect_err("the panic reaches the caller");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"a bug"));
    }

    #[test]
    fn an_inner_budget_gives_the_outer_one_back() {
        let (_, outer) = within(Budget::of(Duration::from_secs(3600)), || {
            let (_, inner) = within(Budget::of(Duration::ZERO), spent).expect("ends");
            assert!(inner.is_some());
            assert!(!spent(), "the outer budget is not spent");
        })
        .expect("ends");
        assert_eq!(outer, None);
    }
}
