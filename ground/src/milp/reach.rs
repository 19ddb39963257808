//! Reachable boxes of the leader at every waypoint.
//!
//! Every feasible trajectory starts at the fixed start state and passes the
//! goal state at one arrival step j. Each velocity component changes by at
//! most a_max·t_s per step and never exceeds v_max (both polytopes lie inside
//! their balls), so interval arithmetic along the trapezoidal position update
//! bounds every position and velocity component at every waypoint, forward
//! from the start and forward/backward from the goal. The intersection is a
//! valid box for *every* feasible trajectory: the big-M constants derived
//! from it never cut off a feasible point, and obstacles a waypoint cannot
//! reach need no binaries at all.

/// A closed interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    fn new(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    fn intersect(self, o: Interval) -> Interval {
        Interval::new(self.lo.max(o.lo), self.hi.min(o.hi))
    }

    fn hull(self, o: Interval) -> Interval {
        Interval::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }

    /// True if the interval is non-empty.
    pub fn is_empty(self) -> bool {
        self.lo > self.hi
    }

    /// True if `x` lies within, with a small tolerance.
    pub fn contains(self, x: f64) -> bool {
        x >= self.lo - 1e-9 && x <= self.hi + 1e-9
    }
}

/// Per-axis boxes of position and velocity at one waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateBox {
    /// Position interval per axis.
    pub p: [Interval; 3],
    /// Velocity interval per axis.
    pub u: [Interval; 3],
}

/// Inputs to the reach computation.
#[derive(Debug, Clone, Copy)]
pub struct ReachInput {
    /// Start position and velocity.
    pub start: ([f64; 3], [f64; 3]),
    /// Goal position and velocity.
    pub goal: ([f64; 3], [f64; 3]),
    /// v_max, a_max.
    pub v_max: f64,
    /// Acceleration limit.
    pub a_max: f64,
    /// t_s.
    pub dt: f64,
    /// N.
    pub steps: usize,
}

/// Boxes forward from a fixed state at step `from`, for steps `from..steps`,
/// or backward for steps `0..=from` when `backward`.
fn propagate(
    input: &ReachInput,
    p0: [f64; 3],
    u0: [f64; 3],
    from: usize,
    backward: bool,
) -> Vec<Option<StateBox>> {
    let mut out = vec![None; input.steps];
    let vlim = Interval::new(-input.v_max, input.v_max);
    let dv = input.a_max * input.dt;
    let mut prev: Option<StateBox> = None;
    let order: Vec<usize> = if backward {
        (0..=from).rev().collect()
    } else {
        (from..input.steps).collect()
    };
    for i in order {
        let k = i.abs_diff(from) as f64;
        let mut b = StateBox {
            p: [Interval::new(0.0, 0.0); 3],
            u: [Interval::new(0.0, 0.0); 3],
        };
        for a in 0..3 {
            b.u[a] = Interval::new(u0[a] - k * dv, u0[a] + k * dv).intersect(vlim);
            b.p[a] = match prev {
                None => Interval::new(p0[a], p0[a]),
                Some(pb) => {
                    let lo = (pb.u[a].lo + b.u[a].lo) * input.dt / 2.0;
                    let hi = (pb.u[a].hi + b.u[a].hi) * input.dt / 2.0;
                    if backward {
                        Interval::new(pb.p[a].lo - hi, pb.p[a].hi - lo)
                    } else {
                        Interval::new(pb.p[a].lo + lo, pb.p[a].hi + hi)
                    }
                }
            };
        }
        out[i] = Some(b);
        prev = Some(b);
    }
    out
}

/// The result: boxes per waypoint and the arrival steps that remain possible.
#[derive(Debug, Clone)]
pub struct Reach {
    /// One box per waypoint, valid for every feasible trajectory.
    pub boxes: Vec<StateBox>,
    /// 0-based arrival steps the goal can be reached at.
    pub arrival_steps: Vec<usize>,
}

/// Computes the boxes for arrival at any of `candidates` (0-based steps).
/// Returns `None` if the goal cannot be reached at any candidate step.
pub fn reach(input: &ReachInput, candidates: &[usize]) -> Option<Reach> {
    let fwd = propagate(input, input.start.0, input.start.1, 0, false);
    let fwd: Vec<StateBox> = fwd.into_iter().map(|b| b.expect("all steps set")).collect();
    let mut arrival_steps = Vec::new();
    let mut goal_hull: Option<Vec<StateBox>> = None;
    for &j in candidates {
        let f = fwd[j];
        let reachable =
            (0..3).all(|a| f.p[a].contains(input.goal.0[a]) && f.u[a].contains(input.goal.1[a]));
        if !reachable {
            continue;
        }
        arrival_steps.push(j);
        let back = propagate(input, input.goal.0, input.goal.1, j, true);
        let ahead = propagate(input, input.goal.0, input.goal.1, j, false);
        let boxes: Vec<StateBox> = (0..input.steps)
            .map(|i| {
                back[i]
                    .or(ahead[i])
                    .expect("every step is before or after j")
            })
            .collect();
        goal_hull = Some(match goal_hull {
            None => boxes,
            Some(h) => h
                .iter()
                .zip(&boxes)
                .map(|(x, y)| StateBox {
                    p: [0, 1, 2].map(|a| x.p[a].hull(y.p[a])),
                    u: [0, 1, 2].map(|a| x.u[a].hull(y.u[a])),
                })
                .collect(),
        });
    }
    let goal_hull = goal_hull?;
    let boxes = fwd
        .iter()
        .zip(&goal_hull)
        .map(|(f, g)| StateBox {
            p: [0, 1, 2].map(|a| f.p[a].intersect(g.p[a])),
            u: [0, 1, 2].map(|a| f.u[a].intersect(g.u[a])),
        })
        .collect();
    Some(Reach {
        boxes,
        arrival_steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> ReachInput {
        ReachInput {
            start: ([0.0, 0.0, 2.0], [0.0, 3.5, 0.0]),
            goal: ([3.0, 40.0, 5.0], [0.0, 3.5, 0.0]),
            v_max: 4.0,
            a_max: 0.4,
            dt: 0.4,
            steps: 60,
        }
    }

    #[test]
    fn constant_velocity_path_lies_in_every_box() {
        // Start = goal dynamics: a straight line at constant speed that hits
        // the goal at step 30 must lie inside the boxes.
        let mut inp = input();
        inp.goal = ([0.0, 3.5 * 0.4 * 30.0, 2.0], [0.0, 3.5, 0.0]);
        let r = reach(&inp, &(30..60).collect::<Vec<_>>()).expect("reachable");
        assert!(r.arrival_steps.contains(&30));
        for (i, b) in r.boxes.iter().enumerate() {
            let y = 3.5 * 0.4 * i as f64;
            assert!(b.p[1].contains(y), "step {i}: {y} not in {:?}", b.p[1]);
            assert!(b.p[0].contains(0.0) && b.u[1].contains(3.5));
        }
    }

    #[test]
    fn early_arrival_steps_are_excluded() {
        // 40 m at no more than 4 m/s needs at least 25 steps of 0.4 s.
        let r = reach(&input(), &(0..60).collect::<Vec<_>>()).expect("reachable");
        assert!(r.arrival_steps.iter().all(|&j| j >= 25));
        assert!(reach(&input(), &[3, 4, 5]).is_none());
    }
}
