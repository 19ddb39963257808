//! Small 3-vector arithmetic on `[f64; 3]`, written once for every crate of
//! the workspace (the onboard core, the ground station and the simulator).
//!
//! Plain functions on arrays rather than a vector type: the plan, the wire
//! format and the QP all carry positions as `[f64; 3]`, and these keep them
//! so. Independent checkers (the verifiers in tests) keep their own
//! arithmetic on purpose, so that a bug here cannot hide itself there.

/// a + b
#[inline]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s·a
#[inline]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a + s·b
#[inline]
pub fn axpy(a: [f64; 3], s: f64, b: [f64; 3]) -> [f64; 3] {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// a · b
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// |a|
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    libm::sqrt(dot(a, a))
}

/// |a − b|
#[inline]
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm(sub(a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_identities_hold_on_a_worked_example() {
        let (a, b) = ([1.0, 2.0, 2.0], [0.0, -1.0, 4.0]);
        assert_eq!(add(a, b), [1.0, 1.0, 6.0]);
        assert_eq!(sub(a, b), [1.0, 3.0, -2.0]);
        assert_eq!(scale(a, -2.0), [-2.0, -4.0, -4.0]);
        assert_eq!(axpy(a, 0.5, b), [1.0, 1.5, 4.0]);
        assert_eq!(dot(a, b), 6.0);
        assert_eq!(norm(a), 3.0);
        assert_eq!(dist(a, a), 0.0);
        let c = cross(a, b);
        assert_eq!(c, [10.0, -4.0, -1.0]);
        assert_eq!(dot(c, a), 0.0);
        assert_eq!(dot(c, b), 0.0);
    }
}
