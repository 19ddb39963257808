//! Guide paths for the warm start: the shortest path from the start to the
//! goal around the inflated obstacles grown by a margin, sampled at the
//! waypoints.
//!
//! The straight line is the guide when nothing blocks it; among obstacles the
//! shortest path is found on the visibility graph of the grown rectangles'
//! corners (exact for rectangles: a shortest path around convex polygons
//! bends only at their corners). The warm start fixes every binary from where
//! the guide points stand, so a guide that threads the obstacles gives a
//! feasible first incumbent where the straight line cannot.

use crate::geometry::Rect;

/// Corners are pushed this much further out than the margin, so that the
/// path's segments keep strictly clear of the rectangles they bend around.
const CORNER_PAD: f64 = 0.05;

/// The shortest polyline from `start` to `goal` that keeps `margin` from
/// every rectangle of `obstacles` (as the MILP's sides do: outside the
/// rectangle grown by `margin`). `None` if the grown rectangles close every
/// way, or if the start or goal lies inside one.
pub fn shortest_path(
    obstacles: &[Rect],
    margin: f64,
    start: [f64; 2],
    goal: [f64; 2],
) -> Option<Vec<[f64; 2]>> {
    let blocked: Vec<Rect> = obstacles.iter().map(|o| o.grown(margin)).collect();
    if blocked
        .iter()
        .any(|o| o.contains(start) || o.contains(goal))
    {
        return None;
    }
    let mut nodes = vec![start, goal];
    for o in obstacles {
        let g = o.grown(margin + CORNER_PAD);
        for c in [
            [g.x_min, g.y_min],
            [g.x_max, g.y_min],
            [g.x_max, g.y_max],
            [g.x_min, g.y_max],
        ] {
            if !blocked.iter().any(|b| b.contains(c)) {
                nodes.push(c);
            }
        }
    }
    let visible = |a: [f64; 2], b: [f64; 2]| !blocked.iter().any(|o| o.segment_intersects(a, b));
    // Dijkstra on the dense visibility graph: O(V²) with V ≤ 4·obstacles + 2.
    let n = nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    loop {
        let u = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
        if u == 1 {
            break;
        }
        done[u] = true;
        for v in 0..n {
            if done[v] || v == u {
                continue;
            }
            let d = dist[u] + length(nodes[u], nodes[v]);
            if d < dist[v] && visible(nodes[u], nodes[v]) {
                dist[v] = d;
                prev[v] = u;
            }
        }
    }
    let mut path = vec![goal];
    let mut at = 1;
    while at != 0 {
        at = prev[at];
        path.push(nodes[at]);
    }
    path.reverse();
    Some(path)
}

fn length(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// `n` guide points: waypoints 0..=`arrival` spread at a constant pace along
/// `path`, then on from the goal along `goal_velocity` every `dt`.
pub fn sample(
    path: &[[f64; 2]],
    n: usize,
    arrival: usize,
    dt: f64,
    goal_velocity: [f64; 3],
) -> Vec<[f64; 2]> {
    let total: f64 = path.windows(2).map(|w| length(w[0], w[1])).sum();
    let goal = *path.last().expect("a path has its start and goal");
    (0..n)
        .map(|i| {
            if i >= arrival {
                let t = (i - arrival) as f64 * dt;
                return [
                    goal[0] + goal_velocity[0] * t,
                    goal[1] + goal_velocity[1] * t,
                ];
            }
            let mut s = total * i as f64 / arrival.max(1) as f64;
            for w in path.windows(2) {
                let l = length(w[0], w[1]);
                if s <= l && l > 0.0 {
                    let f = s / l;
                    return [
                        w[0][0] + f * (w[1][0] - w[0][0]),
                        w[0][1] + f * (w[1][1] - w[0][1]),
                    ];
                }
                s -= l;
            }
            goal
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pillar(x: f64, y: f64) -> Rect {
        Rect::new([x, y], [0.5, 0.5])
    }

    #[test]
    fn nothing_in_the_way_gives_the_straight_line() {
        let p = shortest_path(&[pillar(5.0, 5.0)], 0.5, [0.0, 0.0], [0.0, 10.0]).unwrap();
        assert_eq!(p, vec![[0.0, 0.0], [0.0, 10.0]]);
    }

    #[test]
    fn a_pillar_on_the_line_is_passed_at_the_margin() {
        let obstacles = [pillar(0.0, 5.0)];
        let p = shortest_path(&obstacles, 0.5, [0.0, 0.0], [0.0, 10.0]).unwrap();
        assert_eq!(p.len(), 4, "around two corners: {p:?}");
        for w in p.windows(2) {
            assert!(!obstacles[0].grown(0.5).segment_intersects(w[0], w[1]));
        }
        // One side around the 2 m square: 2·√(1.05² + 3.95²)… plus the side.
        let len: f64 = p.windows(2).map(|w| length(w[0], w[1])).sum();
        let expect = 2.0 * (1.05f64.hypot(3.95)) + 2.1;
        assert!((len - expect).abs() < 1e-9, "{len} vs {expect}");
    }

    #[test]
    fn an_enclosed_start_has_no_path() {
        // Four walls round the start; a wall alone never closes the plane.
        let ring = [
            Rect::new([0.0, 5.0], [5.0, 0.5]),
            Rect::new([0.0, -5.0], [5.0, 0.5]),
            Rect::new([5.0, 0.0], [0.5, 5.0]),
            Rect::new([-5.0, 0.0], [0.5, 5.0]),
        ];
        assert!(shortest_path(&ring, 0.5, [0.0, 0.0], [0.0, 10.0]).is_none());
        assert!(shortest_path(&ring[..3], 0.5, [0.0, 0.0], [0.0, 10.0]).is_some());
    }

    #[test]
    fn samples_keep_a_constant_pace_then_follow_the_goal_velocity() {
        let path = [[0.0, 0.0], [0.0, 4.0], [3.0, 8.0]];
        let s = sample(&path, 6, 3, 0.5, [0.0, 2.0, 0.0]);
        assert_eq!(s[0], [0.0, 0.0]);
        assert!((s[1][1] - 3.0).abs() < 1e-12 && s[1][0].abs() < 1e-12);
        assert!((s[3][0] - 3.0).abs() < 1e-12 && (s[3][1] - 8.0).abs() < 1e-12);
        assert!((s[5][1] - 10.0).abs() < 1e-12);
    }
}
