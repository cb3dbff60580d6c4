/// Quintic smoothstep `6x⁵ − 15x⁴ + 10x³` on `x` clamped to `[0, 1]`, and its derivative
/// with respect to `x`. C² with exact 0 and 1 at the ends, so that a weight built from it
/// reaches exactly zero where a link is lost and the graph changes without a jump in `W`.
pub fn smoothstep(x: f64) -> (f64, f64) {
    if x <= 0.0 {
        (0.0, 0.0)
    } else if x >= 1.0 {
        (1.0, 0.0)
    } else {
        let x2 = x * x;
        let x3 = x2 * x;
        let value = x3 * (10.0 + x * (-15.0 + 6.0 * x));
        let derivative = 30.0 * x2 * (1.0 - x) * (1.0 - x);
        (value, derivative)
    }
}
