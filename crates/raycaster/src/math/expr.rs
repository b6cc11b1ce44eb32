//! Compiled arithmetic expressions in x, y, z: the functions of implicit
//! surfaces.
//!
//! A recursive-descent parser turns the source into a tree once, and the
//! tree is compiled to a flat postfix program (`Vec<Op>`); evaluation runs
//! the program on a fixed-size stack array, with no string handling or
//! allocation per call. One generic interpreter serves three number types:
//! `f64` ([`Expr::eval`]), [`Interval`] ([`Expr::eval_interval`], an
//! enclosure of the values over a box) and a forward-mode dual number
//! ([`Expr::eval_gradient`], the value and its exact gradient up to
//! rounding).
//!
//! Grammar, loosest binding first:
//!
//! ```text
//! expr    = term  { ("+" | "-") term }
//! term    = unary { ("*" | "/") unary }
//! unary   = ("-" | "+") unary | power
//! power   = primary [ "^" unary ]        (right associative: x^2^3 = x^(2^3))
//! primary = number | x | y | z | pi | function "(" args ")" | "(" expr ")"
//! ```
//!
//! so `^` binds tighter than unary minus (`-x^2 = -(x^2)`) and an exponent
//! may carry its own sign (`x^-2`). Numbers: `1`, `2.5`, `1e-3`, `.5`.
//! Functions: `sqrt abs sin cos exp` (one argument), `min max` (two).
//!
//! Powers: an exponent without variables is folded to a constant when the
//! program is compiled. An integer constant (`x^2`, `x^-3`, `x^(1+1)`)
//! compiles to an integer power by repeated squaring: exact in sign for
//! negative `x`, and even powers are never negative. Another constant
//! (`x^0.5`) is a real power, defined for `x ≥ 0` only (NaN below; the
//! interval enclosure drops the negative part). An exponent with variables
//! (`x^y`) means `exp(y · ln x)`, defined for `x > 0` (NaN for `x < 0`; at
//! `x = 0` the IEEE limits of `ln 0 = −∞`). `sqrt` is likewise undefined
//! below 0.
//!
//! Compilation folds every subtree without variables into one constant
//! (computed by the program itself, so `eval` gives the value the unfolded
//! program gives) and fuses a constant operand of `*`, `+`, `-` into the
//! operation (`2*x` → `Scale(2)`, `x - 1` → `AddConst(-1)`: IEEE gives
//! the same results). The "true" function the enclosures bound is the
//! expression with its constants as doubles.
//!
//! For root finding along rays there are two more evaluations:
//! `eval_centred`, the interval value and derivative over a box with an
//! enclosure of the value at its centre (the parts of the mean-value form;
//! for expressions defined on the whole line, `has_mean_value_form`),
//! and `polynomial_along`, the function along a line as a polynomial in
//! the line's parameter (for polynomials of degree ≤ [`MAX_DEGREE`]).
//!
//! Guarantees: `eval_interval` encloses the value `eval` computes at every
//! point of the box (see [`Interval`]); `eval_gradient` returns the same
//! value as `eval` and the gradient by the chain rule at each operation.

use super::elementary::sin_cos;
use super::interval::{int_pow, Interval};
use super::Vec3;

/// Most values the evaluation stack holds: deeper expressions are refused.
pub const MAX_STACK: usize = 32;

/// Why an expression did not parse.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("column {column}: {message}")]
pub struct ExprError {
    /// 1-based column (in characters) of the offending token in the source.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

/// A parsed expression in x, y, z, compiled for evaluation.
#[derive(Clone, Debug)]
pub struct Expr {
    /// Postfix program; its stack never exceeds [`MAX_STACK`].
    ops: Vec<Op>,
    /// The most values its stack holds at once (≤ [`MAX_STACK`]).
    depth: usize,
    /// True when every operation is defined on the whole line (no `sqrt`,
    /// real or variable powers): then the function along a ray is
    /// continuous and Lipschitz wherever its derivative enclosure is
    /// bounded, the condition of the mean-value form.
    total: bool,
    /// The degree of the expression as a polynomial in x, y, z, when it is
    /// one of degree at most [`MAX_DEGREE`] (only `+ - *`, constants and
    /// non-negative integer powers).
    degree: Option<usize>,
    /// Whether the program uses registers (`SinCos`, `Load`).
    registers: bool,
    /// When the expression is `min(a, b)` (or a chain of such) of
    /// polynomials of degree at most [`MAX_DEGREE`] (a union of polynomial
    /// solids, a `min` blend), those polynomials, at most
    /// [`MAX_UNION`]; else empty.
    union: Vec<Expr>,
}

/// Most polynomial pieces [`Expr::union_pieces`] splits a `min` into.
pub const MAX_UNION: usize = 4;

/// The highest degree `Expr::polynomial_along` handles: quartics (tori, the
/// tangle cube, Kummer surfaces); higher degrees take the general path.
pub const MAX_DEGREE: usize = 4;

/// One instruction of the postfix program.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Op {
    Const(f64),
    X,
    Y,
    Z,
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    /// Integer power of the top value.
    Powi(i32),
    /// Real constant power of the top value (defined for x ≥ 0).
    Powf(f64),
    /// `a^b = exp(b · ln a)` of the two top values.
    Pow,
    Sqrt,
    Abs,
    Sin,
    Cos,
    Exp,
    Min,
    Max,
    /// The top value times a constant (`2*x`, `x*2`).
    Scale(f64),
    /// The top value plus a constant (`x + 1`, `x - 1` as `x + (-1)`).
    AddConst(f64),
    /// The sine and cosine of the top value, computed together and kept in
    /// registers `2·pair` (sine) and `2·pair + 1` (cosine); the top value
    /// becomes the sine, or the cosine with `cos`. The program's other
    /// `sin` and `cos` of the same argument are `Load`s of them.
    SinCos {
        pair: u8,
        cos: bool,
    },
    /// Pushes a register's value.
    Load(u8),
}

/// Most sine–cosine pairs a program keeps in registers (further trig
/// functions of shared arguments are computed one by one).
const MAX_PAIRS: usize = 4;

/// Functions by name, with their instruction and number of arguments.
const FUNCTIONS: [(&str, Op, usize); 7] = [
    ("sqrt", Op::Sqrt, 1),
    ("abs", Op::Abs, 1),
    ("sin", Op::Sin, 1),
    ("cos", Op::Cos, 1),
    ("exp", Op::Exp, 1),
    ("min", Op::Min, 2),
    ("max", Op::Max, 2),
];

impl Expr {
    /// Parses and compiles `source`.
    pub fn parse(source: &str) -> Result<Expr, ExprError> {
        let tokens = tokenize(source)?;
        let tree = Parser { tokens, pos: 0 }.parse_all()?;
        let mut compiler = Compiler::sharing_trig(&tree)?;
        compiler.emit(&tree)?;
        let total = !compiler
            .ops
            .iter()
            .any(|op| matches!(op, Op::Sqrt | Op::Powf(_) | Op::Pow));
        let degree = polynomial_degree(&compiler.ops).filter(|&n| n <= MAX_DEGREE);
        let registers = compiler.ops.iter().any(|op| matches!(op, Op::SinCos { .. }));
        let mut union = Vec::new();
        if degree.is_none() && !registers && !min_pieces(&compiler.ops, &mut union) {
            union.clear();
        }
        Ok(Expr {
            ops: compiler.ops,
            depth: compiler.max_depth,
            total,
            degree,
            registers,
            union,
        })
    }

    /// The polynomial pieces of a `min` chain (see the field `union`):
    /// `f = min(p₁, …, pₖ)`, each `pᵢ` a polynomial of degree at most
    /// [`MAX_DEGREE`]; empty for any other expression. Each piece is
    /// compiled from the expression's own instructions, so `f`'s value is
    /// the least of the pieces' values, bit for bit.
    pub(crate) fn union_pieces(&self) -> &[Expr] {
        &self.union
    }

    /// Runs the program on a stack just large enough (a smaller array to
    /// set up per call; the compiler checked the depth).
    #[inline]
    fn run<N: Number>(&self, vars: [N; 3]) -> N {
        const R: usize = 2 * MAX_PAIRS;
        match (self.depth <= 8, self.registers) {
            (true, false) => run::<N, 8, 0>(&self.ops, vars),
            (true, true) => run::<N, 8, R>(&self.ops, vars),
            (false, false) => run::<N, MAX_STACK, 0>(&self.ops, vars),
            (false, true) => run::<N, MAX_STACK, R>(&self.ops, vars),
        }
    }

    /// The value at `p`.
    pub fn eval(&self, p: Vec3) -> f64 {
        self.run([p.x, p.y, p.z])
    }

    /// An enclosure of the values over the box `x × y × z`.
    pub fn eval_interval(&self, x: Interval, y: Interval, z: Interval) -> Interval {
        self.run([x, y, z])
    }

    /// value and gradient (forward-mode automatic differentiation, exact up to rounding)
    pub fn eval_gradient(&self, p: Vec3) -> (f64, Vec3) {
        let vars = [(p.x, Vec3::X), (p.y, Vec3::Y), (p.z, Vec3::Z)].map(|(v, d)| Dual { v, d });
        let r = self.run(vars);
        (r.v, r.d)
    }

    /// The function along the line `p + s·dir` as a polynomial in `s`
    /// (coefficients constant first), when the expression is a polynomial
    /// of degree at most [`MAX_DEGREE`]. The constant term is `eval(p)`, bit
    /// for bit; each other coefficient is the expansion's, with a few
    /// roundings per term (see [`Series`]).
    pub(crate) fn polynomial_along(&self, p: Vec3, dir: Vec3) -> Option<[f64; MAX_DEGREE + 1]> {
        self.degree?;
        let vars = [0, 1, 2].map(|k| Series::linear(p[k], dir[k]));
        Some(self.run(vars).c)
    }

    /// Whether [`Expr::eval_centred`] may be used (see its doc).
    pub(crate) fn has_mean_value_form(&self) -> bool {
        self.total
    }

    /// [`Expr::eval_interval_slope`] over the box `x × y × z`, with an
    /// enclosure of the value over the small box `centre` alongside, in one
    /// pass: for a ray segment `o + t·dir`, `t ∈ [a, b]`, in the box and a
    /// centre box holding `o + m·dir`, the mean-value form
    /// `value(centre) + slope · ([a, b] − m)` encloses the function over the
    /// segment (the function along the ray is Lipschitz, its derivative,
    /// where it exists, lies in the slope, so `f(t) − f(m)` is the integral
    /// of a function in the slope over `[m, t]`). Its overestimation
    /// shrinks with the square of the segment's length where the natural
    /// enclosure's shrinks linearly. Valid only when
    /// [`Expr::has_mean_value_form`]: an operation undefined on part of
    /// the line can cut the segment into pieces between which the function
    /// jumps, whatever its derivative.
    pub(crate) fn eval_centred(
        &self,
        x: Interval,
        y: Interval,
        z: Interval,
        centre: [Interval; 3],
        dir: Vec3,
    ) -> (Interval, Interval, Interval) {
        let boxed = [(x, dir.x), (y, dir.y), (z, dir.z)];
        let mut vars = [Centred {
            s: Slope::constant(0.0),
            c: Interval::point(0.0),
        }; 3];
        for k in 0..3 {
            vars[k] = Centred {
                s: Slope {
                    v: boxed[k].0,
                    d: Interval::point(boxed[k].1),
                },
                c: centre[k],
            };
        }
        let r = self.run(vars);
        (r.s.v, r.s.d, r.c)
    }

    /// Enclosures of the values over the box `x × y × z` and of the
    /// directional derivative `∇f · dir` there (forward mode on intervals):
    /// along a ray `o + t·dir` whose segment lies in the box, the second is
    /// an enclosure of `df/dt`. Where a non-smooth operation (`abs`, `min`,
    /// `max`) meets its kink, the derivative enclosure is the hull of both
    /// sides' (Clarke's generalised derivative), so "excludes 0" still
    /// proves monotonicity.
    pub(crate) fn eval_interval_slope(&self, x: Interval, y: Interval, z: Interval, dir: Vec3) -> (Interval, Interval) {
        let vars = [(x, dir.x), (y, dir.y), (z, dir.z)].map(|(v, d)| Slope {
            v,
            d: Interval::point(d),
        });
        let r = self.run(vars);
        (r.v, r.d)
    }
}

// ---------------------------------------------------------------------------
// Evaluation

/// What the interpreter needs of a number type (also used directly by
/// shapes whose function is fixed, such as the superquadric).
pub(crate) trait Number: Copy {
    fn constant(c: f64) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn neg(self) -> Self;
    fn powi(self, n: i32) -> Self;
    fn powf(self, p: f64) -> Self;
    fn pow(self, e: Self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    /// `(self.sin(), self.cos())`, bit for bit, perhaps sharing work.
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    fn exp(self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    /// `self · c`: the same as `self.mul(Self::constant(c))`, perhaps
    /// cheaper or tighter.
    fn scale(self, c: f64) -> Self {
        self.mul(Self::constant(c))
    }
    /// `self + c`: the same as `self.add(Self::constant(c))`, perhaps
    /// cheaper.
    fn add_const(self, c: f64) -> Self {
        self.add(Self::constant(c))
    }
}

/// Runs the postfix program on a stack of `S` values and `R` registers.
/// The compiler checked that the stack never underflows nor exceeds the
/// program's depth, which the caller makes at most `S`, that every `Load`
/// follows the `SinCos` that sets its register, and the caller gives
/// registers to a program that uses them, so the indexing cannot fail.
#[inline]
fn run<N: Number, const S: usize, const R: usize>(ops: &[Op], vars: [N; 3]) -> N {
    let mut stack = [N::constant(0.0); S];
    let mut registers = [N::constant(0.0); R];
    let mut top = 0;
    for &op in ops {
        let binary = |stack: &mut [N; S], top: &mut usize, f: fn(N, N) -> N| {
            *top -= 1;
            stack[*top - 1] = f(stack[*top - 1], stack[*top]);
        };
        let value = match op {
            Op::Const(c) => N::constant(c),
            Op::X => vars[0],
            Op::Y => vars[1],
            Op::Z => vars[2],
            Op::Load(r) => registers[r as usize],
            Op::SinCos { pair, cos } => {
                let a = &mut stack[top - 1];
                let (sin_a, cos_a) = a.sin_cos();
                registers[2 * pair as usize] = sin_a;
                registers[2 * pair as usize + 1] = cos_a;
                *a = if cos { cos_a } else { sin_a };
                continue;
            }
            Op::Add => {
                binary(&mut stack, &mut top, N::add);
                continue;
            }
            Op::Sub => {
                binary(&mut stack, &mut top, N::sub);
                continue;
            }
            Op::Mul => {
                binary(&mut stack, &mut top, N::mul);
                continue;
            }
            Op::Div => {
                binary(&mut stack, &mut top, N::div);
                continue;
            }
            Op::Pow => {
                binary(&mut stack, &mut top, N::pow);
                continue;
            }
            Op::Min => {
                binary(&mut stack, &mut top, N::min);
                continue;
            }
            Op::Max => {
                binary(&mut stack, &mut top, N::max);
                continue;
            }
            unary => {
                let a = &mut stack[top - 1];
                *a = match unary {
                    Op::Neg => a.neg(),
                    Op::Powi(n) => a.powi(n),
                    Op::Powf(p) => a.powf(p),
                    Op::Sqrt => a.sqrt(),
                    Op::Abs => a.abs(),
                    Op::Sin => a.sin(),
                    Op::Cos => a.cos(),
                    Op::Scale(c) => a.scale(c),
                    Op::AddConst(c) => a.add_const(c),
                    _ => a.exp(),
                };
                continue;
            }
        };
        stack[top] = value;
        top += 1;
    }
    stack[0]
}

/// `x^p` for a real exponent: defined for `x ≥ 0` only.
#[inline]
fn real_pow(x: f64, p: f64) -> f64 {
    if x < 0.0 {
        f64::NAN
    } else {
        x.powf(p)
    }
}

impl Number for f64 {
    fn constant(c: f64) -> Self {
        c
    }
    fn add(self, o: Self) -> Self {
        self + o
    }
    fn sub(self, o: Self) -> Self {
        self - o
    }
    fn mul(self, o: Self) -> Self {
        self * o
    }
    fn div(self, o: Self) -> Self {
        self / o
    }
    fn neg(self) -> Self {
        -self
    }
    fn powi(self, n: i32) -> Self {
        int_pow(self, n)
    }
    fn powf(self, p: f64) -> Self {
        real_pow(self, p)
    }
    fn pow(self, e: Self) -> Self {
        (e * self.ln()).exp()
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn sin(self) -> Self {
        sin_cos(self).0
    }
    fn cos(self) -> Self {
        sin_cos(self).1
    }
    fn sin_cos(self) -> (Self, Self) {
        sin_cos(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    fn scale(self, c: f64) -> Self {
        self * c
    }
    fn add_const(self, c: f64) -> Self {
        self + c
    }
}

impl Number for Interval {
    fn constant(c: f64) -> Self {
        Interval::point(c)
    }
    fn add(self, o: Self) -> Self {
        self + o
    }
    fn sub(self, o: Self) -> Self {
        self - o
    }
    fn mul(self, o: Self) -> Self {
        self * o
    }
    fn div(self, o: Self) -> Self {
        self / o
    }
    fn neg(self) -> Self {
        -self
    }
    fn powi(self, n: i32) -> Self {
        Interval::powi(self, n)
    }
    fn powf(self, p: f64) -> Self {
        Interval::powf(self, p)
    }
    fn pow(self, e: Self) -> Self {
        (e * self.ln()).exp()
    }
    fn sqrt(self) -> Self {
        Interval::sqrt(self)
    }
    fn abs(self) -> Self {
        Interval::abs(self)
    }
    fn sin(self) -> Self {
        Interval::sin(self)
    }
    fn cos(self) -> Self {
        Interval::cos(self)
    }
    fn sin_cos(self) -> (Self, Self) {
        self.narrow_sin_cos().unwrap_or_else(|| (self.sin(), self.cos()))
    }
    fn exp(self) -> Self {
        Interval::exp(self)
    }
    fn min(self, o: Self) -> Self {
        Interval::min(self, o)
    }
    fn max(self, o: Self) -> Self {
        Interval::max(self, o)
    }
    fn scale(self, c: f64) -> Self {
        Interval::scale(self, c)
    }
    fn add_const(self, c: f64) -> Self {
        Interval::add_const(self, c)
    }
}

/// A value with its gradient (forward-mode automatic differentiation).
#[derive(Clone, Copy, Debug)]
struct Dual {
    v: f64,
    d: Vec3,
}

impl Dual {
    /// `f(v)` with derivative `f'(v) · d`.
    #[inline]
    fn chain(self, value: f64, slope: f64) -> Self {
        Dual {
            v: value,
            d: slope * self.d,
        }
    }
}

impl Number for Dual {
    fn constant(c: f64) -> Self {
        Dual { v: c, d: Vec3::ZERO }
    }
    fn add(self, o: Self) -> Self {
        Dual {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
    fn sub(self, o: Self) -> Self {
        Dual {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
    fn mul(self, o: Self) -> Self {
        Dual {
            v: self.v * o.v,
            d: self.d * o.v + o.d * self.v,
        }
    }
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Dual {
            v: q,
            d: (self.d - o.d * q) / o.v,
        }
    }
    fn neg(self) -> Self {
        Dual { v: -self.v, d: -self.d }
    }
    fn powi(self, n: i32) -> Self {
        let slope = if n == 0 { 0.0 } else { n as f64 * int_pow(self.v, n - 1) };
        self.chain(int_pow(self.v, n), slope)
    }
    fn powf(self, p: f64) -> Self {
        self.chain(real_pow(self.v, p), p * real_pow(self.v, p - 1.0))
    }
    fn pow(self, e: Self) -> Self {
        let ln = self.v.ln();
        let r = (e.v * ln).exp();
        Dual {
            v: r,
            d: r * (e.d * ln + self.d * (e.v / self.v)),
        }
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    fn abs(self) -> Self {
        self.chain(self.v.abs(), if self.v < 0.0 { -1.0 } else { 1.0 })
    }
    fn sin(self) -> Self {
        let (sin, cos) = sin_cos(self.v);
        self.chain(sin, cos)
    }
    fn cos(self) -> Self {
        let (sin, cos) = sin_cos(self.v);
        self.chain(cos, -sin)
    }
    fn sin_cos(self) -> (Self, Self) {
        let (sin, cos) = sin_cos(self.v);
        (self.chain(sin, cos), self.chain(cos, -sin))
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    fn min(self, o: Self) -> Self {
        if o.v < self.v {
            o
        } else {
            self
        }
    }
    fn max(self, o: Self) -> Self {
        if o.v > self.v {
            o
        } else {
            self
        }
    }
    fn scale(self, c: f64) -> Self {
        Dual {
            v: self.v * c,
            d: self.d * c,
        }
    }
    fn add_const(self, c: f64) -> Self {
        Dual {
            v: self.v + c,
            d: self.d,
        }
    }
}

/// An interval with an enclosure of its derivative along one direction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Slope {
    /// Enclosure of the values.
    pub(crate) v: Interval,
    /// Enclosure of the derivative.
    pub(crate) d: Interval,
}

impl Slope {
    /// `f(v)` with derivative `f'(v) · d`, given enclosures of both.
    #[inline]
    fn chain(self, value: Interval, slope: Interval) -> Self {
        Slope {
            v: value,
            d: slope * self.d,
        }
    }
}

/// The smallest interval holding both.
#[inline]
fn hull(a: Interval, b: Interval) -> Interval {
    if a.is_empty() {
        return b;
    }
    if b.is_empty() {
        return a;
    }
    Interval {
        lo: a.lo.min(b.lo),
        hi: a.hi.max(b.hi),
    }
}

impl Number for Slope {
    fn constant(c: f64) -> Self {
        Slope {
            v: Interval::point(c),
            d: Interval::point(0.0),
        }
    }
    fn add(self, o: Self) -> Self {
        Slope {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
    fn sub(self, o: Self) -> Self {
        Slope {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
    fn mul(self, o: Self) -> Self {
        Slope {
            v: self.v * o.v,
            d: self.d * o.v + o.d * self.v,
        }
    }
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Slope {
            v: q,
            d: (self.d - o.d * q) / o.v,
        }
    }
    fn neg(self) -> Self {
        Slope { v: -self.v, d: -self.d }
    }
    fn powi(self, n: i32) -> Self {
        // x² and (x²)², as `Interval::powi` (and `int_pow`) compute them,
        // with the derivative 2x·dx at each squaring: exact in sign and
        // without the general path's extra power.
        let square = |s: Slope| Slope {
            v: s.v.square(),
            d: (s.v * s.d).twice(),
        };
        match n {
            1 => return self,
            2 => return square(self),
            4 => return square(square(self)),
            _ => {}
        }
        let slope = if n == 0 {
            Interval::point(0.0)
        } else {
            Interval::point(n as f64) * self.v.powi(n - 1)
        };
        self.chain(self.v.powi(n), slope)
    }
    fn powf(self, p: f64) -> Self {
        self.chain(self.v.powf(p), Interval::point(p) * self.v.powf(p - 1.0))
    }
    fn pow(self, e: Self) -> Self {
        let ln = self.v.ln();
        let r = (e.v * ln).exp();
        Slope {
            v: r,
            d: r * (e.d * ln + self.d * (e.v / self.v)),
        }
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, Interval::point(0.5) / s)
    }
    fn abs(self) -> Self {
        let sign = if self.v.lo >= 0.0 {
            Interval::point(1.0)
        } else if self.v.hi <= 0.0 {
            Interval::point(-1.0)
        } else {
            Interval::new(-1.0, 1.0)
        };
        self.chain(self.v.abs(), sign)
    }
    fn sin(self) -> Self {
        let (sin, cos) = self.v.sin_cos();
        self.chain(sin, cos)
    }
    fn cos(self) -> Self {
        let (sin, cos) = self.v.sin_cos();
        self.chain(cos, -sin)
    }
    fn sin_cos(self) -> (Self, Self) {
        let (sin, cos) = self.v.sin_cos();
        (self.chain(sin, cos), self.chain(cos, -sin))
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    fn scale(self, c: f64) -> Self {
        Slope {
            v: self.v.scale(c),
            d: self.d.scale(c),
        }
    }
    fn add_const(self, c: f64) -> Self {
        Slope {
            v: self.v.add_const(c),
            d: self.d,
        }
    }
    fn min(self, o: Self) -> Self {
        let d = if self.v.hi < o.v.lo {
            self.d
        } else if o.v.hi < self.v.lo {
            o.d
        } else {
            hull(self.d, o.d)
        };
        Slope { v: self.v.min(o.v), d }
    }
    fn max(self, o: Self) -> Self {
        let d = if self.v.lo > o.v.hi {
            self.d
        } else if o.v.lo > self.v.hi {
            o.d
        } else {
            hull(self.d, o.d)
        };
        Slope { v: self.v.max(o.v), d }
    }
}

/// A [`Slope`] over a box with an enclosure of the value at a point of it
/// (its centre, itself a small box): the parts of the mean-value form.
#[derive(Clone, Copy, Debug)]
struct Centred {
    s: Slope,
    c: Interval,
}

impl Number for Centred {
    fn constant(c: f64) -> Self {
        Centred {
            s: Slope::constant(c),
            c: Interval::point(c),
        }
    }
    fn add(self, o: Self) -> Self {
        Centred {
            s: self.s.add(o.s),
            c: self.c + o.c,
        }
    }
    fn sub(self, o: Self) -> Self {
        Centred {
            s: self.s.sub(o.s),
            c: self.c - o.c,
        }
    }
    fn mul(self, o: Self) -> Self {
        Centred {
            s: self.s.mul(o.s),
            c: self.c * o.c,
        }
    }
    fn div(self, o: Self) -> Self {
        Centred {
            s: self.s.div(o.s),
            c: self.c / o.c,
        }
    }
    fn neg(self) -> Self {
        Centred {
            s: self.s.neg(),
            c: -self.c,
        }
    }
    fn powi(self, n: i32) -> Self {
        Centred {
            s: self.s.powi(n),
            c: self.c.powi(n),
        }
    }
    fn powf(self, p: f64) -> Self {
        Centred {
            s: self.s.powf(p),
            c: self.c.powf(p),
        }
    }
    fn pow(self, e: Self) -> Self {
        Centred {
            s: self.s.pow(e.s),
            c: Number::pow(self.c, e.c),
        }
    }
    fn sqrt(self) -> Self {
        Centred {
            s: self.s.sqrt(),
            c: self.c.sqrt(),
        }
    }
    fn abs(self) -> Self {
        Centred {
            s: self.s.abs(),
            c: self.c.abs(),
        }
    }
    fn sin(self) -> Self {
        Centred {
            s: self.s.sin(),
            c: self.c.sin(),
        }
    }
    fn cos(self) -> Self {
        Centred {
            s: self.s.cos(),
            c: self.c.cos(),
        }
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s_sin, s_cos) = self.s.sin_cos();
        let (c_sin, c_cos) = Number::sin_cos(self.c);
        (Centred { s: s_sin, c: c_sin }, Centred { s: s_cos, c: c_cos })
    }
    fn exp(self) -> Self {
        Centred {
            s: self.s.exp(),
            c: self.c.exp(),
        }
    }
    fn min(self, o: Self) -> Self {
        Centred {
            s: self.s.min(o.s),
            c: self.c.min(o.c),
        }
    }
    fn max(self, o: Self) -> Self {
        Centred {
            s: self.s.max(o.s),
            c: self.c.max(o.c),
        }
    }
    fn scale(self, c: f64) -> Self {
        Centred {
            s: self.s.scale(c),
            c: self.c.scale(c),
        }
    }
    fn add_const(self, c: f64) -> Self {
        Centred {
            s: self.s.add_const(c),
            c: self.c.add_const(c),
        }
    }
}

/// A polynomial in one variable of degree at most [`MAX_DEGREE`], with
/// `f64` coefficients: what the expression is along a line when it is a
/// polynomial (see [`Expr::polynomial_along`]). Each operation is the
/// truncated product or sum of the coefficients; nothing is truncated in
/// fact, as no intermediate value of a polynomial program has a higher
/// degree than the whole. The constant coefficients go through exactly the
/// operations `eval` performs on the base point (products and sums in the
/// same order, no fused multiply–add), so the constant term is `eval`'s
/// value there, bit for bit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Series {
    /// Coefficients, constant first; those above `degree` are 0.
    c: [f64; MAX_DEGREE + 1],
    degree: usize,
}

impl Series {
    /// The answer to an operation that leaves the polynomials, which the
    /// compiler's degree check keeps from happening: NaN everywhere.
    const UNDEFINED: Self = Self {
        c: [f64::NAN; MAX_DEGREE + 1],
        degree: MAX_DEGREE,
    };

    /// `a + b·s`.
    fn linear(a: f64, b: f64) -> Self {
        let mut p = Self::constant(a);
        if b != 0.0 {
            p.c[1] = b;
            p.degree = 1;
        }
        p
    }

    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut p = self;
        for k in 0..=self.degree {
            p.c[k] = f(self.c[k]);
        }
        p
    }
}

impl Number for Series {
    fn constant(c: f64) -> Self {
        let mut c0 = [0.0; MAX_DEGREE + 1];
        c0[0] = c;
        Self { c: c0, degree: 0 }
    }
    fn add(self, o: Self) -> Self {
        let mut p = if self.degree >= o.degree { self } else { o };
        for k in 0..=self.degree.min(o.degree) {
            p.c[k] = self.c[k] + o.c[k];
        }
        p
    }
    fn sub(self, o: Self) -> Self {
        self.add(o.neg())
    }
    fn mul(self, o: Self) -> Self {
        let degree = self.degree + o.degree;
        if degree > MAX_DEGREE {
            return Self::UNDEFINED;
        }
        let mut p = Self::constant(0.0);
        p.degree = degree;
        for i in 0..=self.degree {
            for j in 0..=o.degree {
                let term = self.c[i] * o.c[j];
                p.c[i + j] = if (i, j) == (0, 0) { term } else { p.c[i + j] + term };
            }
        }
        p
    }
    fn div(self, _: Self) -> Self {
        Self::UNDEFINED
    }
    fn neg(self) -> Self {
        self.map(|c| -c)
    }
    fn powi(self, n: i32) -> Self {
        if n < 0 {
            return Self::UNDEFINED;
        }
        // Repeated squaring in `int_pow`'s order (whose first product,
        // 1·base, is exact), so the constant term is `int_pow`'s value.
        let (mut base, mut k) = (self, n.unsigned_abs());
        let mut acc: Option<Self> = None;
        while k > 0 {
            if k & 1 == 1 {
                acc = Some(acc.map_or(base, |a| a.mul(base)));
            }
            k >>= 1;
            if k > 0 {
                base = base.mul(base);
            }
        }
        acc.unwrap_or(Self::constant(1.0))
    }
    fn powf(self, _: f64) -> Self {
        Self::UNDEFINED
    }
    fn pow(self, _: Self) -> Self {
        Self::UNDEFINED
    }
    fn sqrt(self) -> Self {
        Self::UNDEFINED
    }
    fn abs(self) -> Self {
        Self::UNDEFINED
    }
    fn sin(self) -> Self {
        Self::UNDEFINED
    }
    fn cos(self) -> Self {
        Self::UNDEFINED
    }
    fn exp(self) -> Self {
        Self::UNDEFINED
    }
    fn min(self, _: Self) -> Self {
        Self::UNDEFINED
    }
    fn max(self, _: Self) -> Self {
        Self::UNDEFINED
    }
    fn scale(self, c: f64) -> Self {
        self.map(|k| k * c)
    }
    fn add_const(self, c: f64) -> Self {
        let mut p = self;
        p.c[0] = self.c[0] + c;
        p
    }
}

/// Splits the postfix program `ops` of `min(a, b)` (its last instruction
/// a `Min`) into the programs of `a` and `b`: `b` is the shortest suffix
/// before the `Min` that leaves one value on the stack.
fn split_min(ops: &[Op]) -> Option<(&[Op], &[Op])> {
    let (last, rest) = ops.split_last()?;
    if *last != Op::Min {
        return None;
    }
    // Values still to be produced, walking back from the `Min`'s second
    // operand: each instruction produces one and consumes its arity.
    let mut need = 1usize;
    for i in (0..rest.len()).rev() {
        need = need - 1 + arity(rest[i]);
        if need == 0 {
            return Some((&rest[..i], &rest[i..]));
        }
    }
    None
}

/// Appends to `out` the polynomial pieces of the `min` chain `ops` (see
/// [`Expr::union_pieces`]); false when `ops` is not such a chain or has
/// more than [`MAX_UNION`] pieces.
fn min_pieces(ops: &[Op], out: &mut Vec<Expr>) -> bool {
    if let Some((a, b)) = split_min(ops) {
        return min_pieces(a, out) && min_pieces(b, out);
    }
    let degree = polynomial_degree(ops).filter(|&n| n <= MAX_DEGREE);
    if out.len() == MAX_UNION || degree.is_none() {
        return false;
    }
    out.push(Expr {
        ops: ops.to_vec(),
        depth: stack_depth(ops),
        total: true,
        degree,
        registers: false,
        union: Vec::new(),
    });
    true
}

/// How many values instruction `op` takes from the stack (each leaves one).
fn arity(op: Op) -> usize {
    match op {
        Op::Const(_) | Op::X | Op::Y | Op::Z | Op::Load(_) => 0,
        Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Pow | Op::Min | Op::Max => 2,
        _ => 1,
    }
}

/// The most values the postfix program `ops` holds at once.
fn stack_depth(ops: &[Op]) -> usize {
    let (mut depth, mut most) = (0usize, 0usize);
    for &op in ops {
        depth = depth + 1 - arity(op);
        most = most.max(depth);
    }
    most
}

/// The degree of the program as a polynomial in x, y, z, or `None` when
/// it uses an operation other than `+ - *`, constants and non-negative
/// integer powers.
fn polynomial_degree(ops: &[Op]) -> Option<usize> {
    let mut stack: Vec<usize> = Vec::new();
    for &op in ops {
        let d = match op {
            Op::Const(_) => 0,
            Op::X | Op::Y | Op::Z => 1,
            Op::Neg | Op::Scale(_) | Op::AddConst(_) => stack.pop()?,
            Op::Powi(n) if n >= 0 => stack.pop()?.checked_mul(n as usize)?,
            Op::Add | Op::Sub => {
                let b = stack.pop()?;
                stack.pop()?.max(b)
            }
            Op::Mul => {
                let b = stack.pop()?;
                stack.pop()? + b
            }
            _ => return None,
        };
        stack.push(d);
    }
    stack.pop()
}

// ---------------------------------------------------------------------------
// Tokens

#[derive(Clone, Debug, PartialEq)]
enum TokenKind {
    Number(f64),
    Name,
    /// One of `+ - * / ^ ( ) ,`.
    Symbol(char),
    End,
}

#[derive(Clone, Debug)]
struct Token {
    kind: TokenKind,
    /// The source text (for messages).
    text: String,
    /// 1-based column of its first character.
    column: usize,
}

impl Token {
    fn error(&self, message: impl Into<String>) -> ExprError {
        ExprError {
            column: self.column,
            message: message.into(),
        }
    }

    /// How a message names this token.
    fn describe(&self) -> String {
        match self.kind {
            TokenKind::End => "the end of the expression".into(),
            _ => format!("`{}`", self.text),
        }
    }

    fn is(&self, c: char) -> bool {
        self.kind == TokenKind::Symbol(c)
    }
}

fn tokenize(source: &str) -> Result<Vec<Token>, ExprError> {
    let chars: Vec<char> = source.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        let token = |kind, end: usize| Token {
            kind,
            text: chars[start..end].iter().collect(),
            column: start + 1,
        };
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            i = number_end(&chars, i);
            let t = token(TokenKind::End, i);
            let value = t
                .text
                .parse::<f64>()
                .map_err(|_| t.error(format!("number `{}` does not parse", t.text)))?;
            tokens.push(Token {
                kind: TokenKind::Number(value),
                ..t
            });
        } else if c.is_alphabetic() || c == '_' {
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push(token(TokenKind::Name, i));
        } else if "+-*/^(),".contains(c) {
            i += 1;
            tokens.push(token(TokenKind::Symbol(c), i));
        } else {
            return Err(token(TokenKind::End, i + 1).error(format!("unexpected character `{c}`")));
        }
    }
    tokens.push(Token {
        kind: TokenKind::End,
        text: String::new(),
        column: chars.len() + 1,
    });
    Ok(tokens)
}

/// End of a number starting at `i`: digits and points, then an optional
/// exponent (`e`, an optional sign, digits). What `parse` rejects (`1.2.3`,
/// `1e`) is reported as a whole.
fn number_end(chars: &[char], mut i: usize) -> usize {
    let digit_or_point = |c: char| c.is_ascii_digit() || c == '.';
    while i < chars.len() && digit_or_point(chars[i]) {
        i += 1;
    }
    if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
        i += 1;
        if i < chars.len() && (chars[i] == '+' || chars[i] == '-') {
            i += 1;
        }
        while i < chars.len() && chars[i].is_ascii_alphanumeric() {
            i += 1;
        }
    }
    i
}

// ---------------------------------------------------------------------------
// Syntax tree

#[derive(Debug)]
struct Node {
    kind: NodeKind,
    /// Column of the token that made this node (for stack-depth errors).
    column: usize,
}

#[derive(Debug)]
enum NodeKind {
    Number(f64),
    /// `Op::X`, `Op::Y` or `Op::Z`.
    Variable(Op),
    Unary(Op, Box<Node>),
    Binary(Op, Box<Node>, Box<Node>),
    Power(Box<Node>, Box<Node>),
}

impl Node {
    fn new(kind: NodeKind, column: usize) -> Self {
        Self { kind, column }
    }

    fn has_variables(&self) -> bool {
        match &self.kind {
            NodeKind::Number(_) => false,
            NodeKind::Variable(_) => true,
            NodeKind::Unary(_, a) => a.has_variables(),
            NodeKind::Binary(_, a, b) | NodeKind::Power(a, b) => a.has_variables() || b.has_variables(),
        }
    }
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
}

impl Parser {
    fn peek(&self) -> &Token {
        &self.tokens[self.pos]
    }

    fn next(&mut self) -> Token {
        let t = self.tokens[self.pos].clone();
        if t.kind != TokenKind::End {
            self.pos += 1;
        }
        t
    }

    fn parse_all(mut self) -> Result<Node, ExprError> {
        if self.peek().kind == TokenKind::End {
            return Err(ExprError {
                column: 1,
                message: "empty expression".into(),
            });
        }
        let tree = self.expr()?;
        let t = self.peek();
        if t.is(')') {
            return Err(t.error("unbalanced parentheses: `)` without a matching `(`"));
        }
        if t.kind != TokenKind::End {
            return Err(t.error(format!("unexpected {} after the end of the expression", t.describe())));
        }
        Ok(tree)
    }

    fn expr(&mut self) -> Result<Node, ExprError> {
        let mut left = self.term()?;
        while self.peek().is('+') || self.peek().is('-') {
            let t = self.next();
            let op = if t.is('+') { Op::Add } else { Op::Sub };
            let right = self.term()?;
            left = Node::new(NodeKind::Binary(op, Box::new(left), Box::new(right)), t.column);
        }
        Ok(left)
    }

    fn term(&mut self) -> Result<Node, ExprError> {
        let mut left = self.unary()?;
        while self.peek().is('*') || self.peek().is('/') {
            let t = self.next();
            let op = if t.is('*') { Op::Mul } else { Op::Div };
            let right = self.unary()?;
            left = Node::new(NodeKind::Binary(op, Box::new(left), Box::new(right)), t.column);
        }
        Ok(left)
    }

    fn unary(&mut self) -> Result<Node, ExprError> {
        if self.peek().is('-') {
            let t = self.next();
            let operand = self.unary()?;
            return Ok(Node::new(NodeKind::Unary(Op::Neg, Box::new(operand)), t.column));
        }
        if self.peek().is('+') {
            self.next();
            return self.unary();
        }
        self.power()
    }

    fn power(&mut self) -> Result<Node, ExprError> {
        let base = self.primary()?;
        if !self.peek().is('^') {
            return Ok(base);
        }
        let t = self.next();
        let exponent = self.unary()?;
        Ok(Node::new(NodeKind::Power(Box::new(base), Box::new(exponent)), t.column))
    }

    fn primary(&mut self) -> Result<Node, ExprError> {
        let t = self.next();
        match t.kind {
            TokenKind::Number(v) => Ok(Node::new(NodeKind::Number(v), t.column)),
            TokenKind::Name => self.name(t),
            TokenKind::Symbol('(') => {
                let inner = self.expr()?;
                self.close(&t, "`)`")?;
                Ok(inner)
            }
            _ => Err(t.error(format!(
                "expected a number, variable, function or `(`, found {}",
                t.describe()
            ))),
        }
    }

    /// A variable, `pi`, or a function call.
    fn name(&mut self, t: Token) -> Result<Node, ExprError> {
        let variable = match t.text.as_str() {
            "x" => Some(Op::X),
            "y" => Some(Op::Y),
            "z" => Some(Op::Z),
            _ => None,
        };
        if let Some(v) = variable {
            return Ok(Node::new(NodeKind::Variable(v), t.column));
        }
        if t.text == "pi" {
            return Ok(Node::new(NodeKind::Number(std::f64::consts::PI), t.column));
        }
        let function = FUNCTIONS.iter().find(|f| f.0 == t.text);
        match (function, self.peek().is('(')) {
            (Some(&(_, op, arity)), true) => self.call(t, op, arity),
            (Some(_), false) => Err(t.error(format!("function `{}` needs its arguments in parentheses", t.text))),
            (None, true) => {
                let known: Vec<&str> = FUNCTIONS.iter().map(|f| f.0).collect();
                Err(t.error(format!(
                    "unknown function `{}`: expected one of {}",
                    t.text,
                    known.join(", ")
                )))
            }
            (None, false) => Err(t.error(format!("unknown variable `{}`: expected x, y or z", t.text))),
        }
    }

    fn call(&mut self, name: Token, op: Op, arity: usize) -> Result<Node, ExprError> {
        let open = self.next();
        let mut args = vec![self.expr()?];
        while self.peek().is(',') {
            self.next();
            args.push(self.expr()?);
        }
        self.close(&open, "`,` or `)`")?;
        if args.len() != arity {
            let s = if arity == 1 { "" } else { "s" };
            return Err(name.error(format!(
                "function `{}` takes {arity} argument{s}, found {}",
                name.text,
                args.len()
            )));
        }
        let mut args = args.into_iter().map(Box::new);
        let first = args.next().expect("one argument at least");
        let kind = match args.next() {
            Some(second) => NodeKind::Binary(op, first, second),
            None => NodeKind::Unary(op, first),
        };
        Ok(Node::new(kind, name.column))
    }

    /// Consumes the `)` matching `open`.
    fn close(&mut self, open: &Token, expected: &str) -> Result<(), ExprError> {
        let t = self.peek();
        if t.is(')') {
            self.next();
            return Ok(());
        }
        if t.kind == TokenKind::End {
            return Err(open.error("unbalanced parentheses: this `(` is never closed"));
        }
        Err(t.error(format!("expected {expected}, found {}", t.describe())))
    }
}

// ---------------------------------------------------------------------------
// Compilation

#[derive(Default)]
struct Compiler {
    ops: Vec<Op>,
    /// The arguments of `sin` and `cos` that the program takes more than
    /// once (compiled, as the key), each with its register pair and
    /// whether its `SinCos` has been emitted.
    shared_trig: Vec<(Vec<Op>, u8, bool)>,
    /// Stack height after the ops so far.
    depth: usize,
    /// The greatest height so far.
    max_depth: usize,
    /// Fold subtrees without variables into constants, and a constant
    /// operand of `+ - *` into the operation (`Scale`, `AddConst`).
    fold: bool,
}

impl Compiler {
    fn folding() -> Self {
        Self {
            fold: true,
            ..Self::default()
        }
    }

    /// The folding compiler, sharing one `SinCos` among the `sin` and
    /// `cos` of an argument that `tree` takes more than once (the gyroid's
    /// `sin(2*x)` and `cos(2*x)`): the same values, bit for bit, as each
    /// `sin_cos` is, for half the work.
    fn sharing_trig(tree: &Node) -> Result<Self, ExprError> {
        let mut uses: Vec<(Vec<Op>, usize)> = Vec::new();
        trig_arguments(tree, &mut |key| match uses.iter_mut().find(|(k, _)| *k == key) {
            Some((_, n)) => *n += 1,
            None => uses.push((key, 1)),
        })?;
        let shared = uses.into_iter().filter(|(_, n)| *n > 1).take(MAX_PAIRS);
        Ok(Self {
            shared_trig: shared.zip(0u8..).map(|((key, _), pair)| (key, pair, false)).collect(),
            ..Self::folding()
        })
    }

    /// For `sin(a)` or `cos(a)` (`op`) with a shared argument: its `Load`,
    /// or `a` and the `SinCos` that fills the registers. False when `a` is
    /// not shared.
    fn emit_shared_trig(&mut self, op: Op, a: &Node, node: &Node) -> Result<bool, ExprError> {
        if self.shared_trig.is_empty() {
            return Ok(false);
        }
        let key = compiled(a)?;
        let Some(i) = self.shared_trig.iter().position(|(k, _, _)| *k == key) else {
            return Ok(false);
        };
        let (_, pair, emitted) = self.shared_trig[i];
        let cos = op == Op::Cos;
        if emitted {
            self.push(Op::Load(2 * pair + u8::from(cos)), node)?;
        } else {
            self.emit(a)?;
            self.ops.push(Op::SinCos { pair, cos });
            self.shared_trig[i].2 = true;
        }
        Ok(true)
    }

    fn emit(&mut self, node: &Node) -> Result<(), ExprError> {
        if self.fold && !matches!(node.kind, NodeKind::Number(_)) {
            if let Some(c) = constant(node)? {
                return self.push(Op::Const(c), node);
            }
        }
        match &node.kind {
            NodeKind::Number(c) => self.push(Op::Const(*c), node),
            NodeKind::Variable(v) => self.push(*v, node),
            NodeKind::Unary(op @ (Op::Sin | Op::Cos), a) if self.emit_shared_trig(*op, a, node)? => Ok(()),
            NodeKind::Unary(op, a) => {
                self.emit(a)?;
                self.ops.push(*op);
                Ok(())
            }
            NodeKind::Binary(op, a, b) if self.fold => {
                // Each rewrite gives the same f64 result as the plain
                // operation: `*` and `+` commute, `x - c` is `x + (-c)` and
                // `c - x` is `(-x) + c` in IEEE arithmetic.
                let (ca, cb) = (constant(a)?, constant(b)?);
                let with_constant = match (op, ca, cb) {
                    (Op::Mul, Some(c), None) => Some((b, None, Op::Scale(c))),
                    (Op::Mul, None, Some(c)) => Some((a, None, Op::Scale(c))),
                    (Op::Add, Some(c), None) => Some((b, None, Op::AddConst(c))),
                    (Op::Add, None, Some(c)) => Some((a, None, Op::AddConst(c))),
                    (Op::Sub, None, Some(c)) => Some((a, None, Op::AddConst(-c))),
                    (Op::Sub, Some(c), None) => Some((b, Some(Op::Neg), Op::AddConst(c))),
                    _ => None,
                };
                match with_constant {
                    Some((operand, first, op)) => {
                        self.emit(operand)?;
                        self.ops.extend(first);
                        self.ops.push(op);
                        Ok(())
                    }
                    None => self.binary(*op, a, b),
                }
            }
            NodeKind::Binary(op, a, b) => self.binary(*op, a, b),
            NodeKind::Power(base, exponent) => match constant(exponent)? {
                Some(c) => {
                    self.emit(base)?;
                    self.ops.push(power_of(c));
                    Ok(())
                }
                None => self.binary(Op::Pow, base, exponent),
            },
        }
    }

    fn binary(&mut self, op: Op, a: &Node, b: &Node) -> Result<(), ExprError> {
        self.emit(a)?;
        self.emit(b)?;
        self.ops.push(op);
        self.depth -= 1;
        Ok(())
    }

    fn push(&mut self, op: Op, node: &Node) -> Result<(), ExprError> {
        self.depth += 1;
        self.max_depth = self.max_depth.max(self.depth);
        if self.depth > MAX_STACK {
            return Err(ExprError {
                column: node.column,
                message: format!(
                    "expression nested too deeply: evaluating it needs more than {MAX_STACK} stack values"
                ),
            });
        }
        self.ops.push(op);
        Ok(())
    }
}

/// The subtree as the folding compiler emits it on its own (no shared
/// registers): equal programs compute equal values.
fn compiled(node: &Node) -> Result<Vec<Op>, ExprError> {
    let mut c = Compiler::folding();
    c.emit(node)?;
    Ok(c.ops)
}

/// Hands `found` the compiled argument of every `sin` and `cos` in the
/// tree whose value depends on the variables (constant ones are folded).
fn trig_arguments(node: &Node, found: &mut impl FnMut(Vec<Op>)) -> Result<(), ExprError> {
    match &node.kind {
        NodeKind::Number(_) | NodeKind::Variable(_) => {}
        NodeKind::Unary(op, a) => {
            if matches!(op, Op::Sin | Op::Cos) && a.has_variables() {
                found(compiled(a)?);
            }
            trig_arguments(a, found)?;
        }
        NodeKind::Binary(_, a, b) | NodeKind::Power(a, b) => {
            trig_arguments(a, found)?;
            trig_arguments(b, found)?;
        }
    }
    Ok(())
}

/// The value of a subtree without variables, computed as the program
/// would compute it; `None` when it has variables.
fn constant(node: &Node) -> Result<Option<f64>, ExprError> {
    if node.has_variables() {
        return Ok(None);
    }
    let mut c = Compiler::default();
    c.emit(node)?;
    Ok(Some(run::<f64, MAX_STACK, 0>(&c.ops, [0.0; 3])))
}

/// The instruction raising to the constant power `c`.
fn power_of(c: f64) -> Op {
    let integer = c.fract() == 0.0 && c.abs() <= i32::MAX as f64;
    if integer {
        Op::Powi(c as i32)
    } else {
        Op::Powf(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn eval(source: &str, p: Vec3) -> f64 {
        Expr::parse(source).unwrap().eval(p)
    }

    fn err(source: &str) -> ExprError {
        Expr::parse(source).unwrap_err()
    }

    const P: Vec3 = Vec3::new(2.0, 3.0, 5.0);

    /// A small deterministic generator of uniforms in [0, 1).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn numbers_and_variables() {
        assert_eq!(eval("1", P), 1.0);
        assert_eq!(eval("2.5", P), 2.5);
        assert_eq!(eval("1e-3", P), 1e-3);
        assert_eq!(eval(".5", P), 0.5);
        assert_eq!(eval("2E+2", P), 200.0);
        assert_eq!(eval("x", P), 2.0);
        assert_eq!(eval("y", P), 3.0);
        assert_eq!(eval("z", P), 5.0);
        assert_eq!(eval("pi", P), std::f64::consts::PI);
    }

    #[test]
    fn precedence_and_associativity() {
        assert_eq!(eval("1 + 2 * 3", P), 7.0);
        assert_eq!(eval("(1 + 2) * 3", P), 9.0);
        assert_eq!(eval("8 - 2 - 1", P), 5.0, "left associative");
        assert_eq!(eval("8 / 4 / 2", P), 1.0, "left associative");
        assert_eq!(eval("2 ^ 3 ^ 2", P), 512.0, "right associative");
        assert_eq!(eval("-x^2", P), -4.0, "^ binds tighter than unary minus");
        assert_eq!(eval("(-x)^2", P), 4.0);
        assert_eq!(eval("2^-1", P), 0.5, "signed exponent");
        assert!((eval("2^-x^2", P) - 1.0 / 16.0).abs() < 1e-16, "2^(-(x^2))");
        assert_eq!(eval("- - x", P), 2.0);
        assert_eq!(eval("+x", P), 2.0);
        assert_eq!(eval("x*y^2", P), 18.0);
        assert_eq!(eval("-2*x", P), -4.0);
        assert_eq!(eval("x - -y", P), 5.0);
        assert_eq!(eval("2*x^2/y", P), 8.0 / 3.0);
    }

    #[test]
    fn functions() {
        assert_eq!(eval("sqrt(x + 2)", P), 2.0);
        assert_eq!(eval("abs(x - y)", P), 1.0);
        assert_eq!(eval("min(x, y) + max(y, z)", P), 7.0);
        assert_eq!(eval("exp(0)", P), 1.0);
        assert_eq!(eval("sin(0) + cos(0)", P), 1.0);
        assert_eq!(eval("max(min(x, 1), -1)", P), 1.0);
    }

    /// Integer exponents are integer powers: exact and sign-correct for
    /// negative bases, where a real power would be NaN.
    #[test]
    fn integer_and_real_powers() {
        let q = Vec3::new(-1.5, -2.0, 4.0);
        assert_eq!(eval("x^2", q), 2.25);
        assert_eq!(eval("x^3", q), -3.375);
        assert_eq!(eval("y^(1+2)", q), -8.0, "constant exponent folded");
        assert_eq!(eval("y^-1", q), -0.5);
        assert_eq!(eval("x^0", q), 1.0);
        assert_eq!(eval("z^0.5", q), 2.0);
        assert!(eval("x^0.5", q).is_nan(), "real power of a negative base");
        assert!(
            (eval("z^(y+3)", q) - 4.0).abs() < 1e-14,
            "variable exponent: exp(y ln x)"
        );
        assert!((eval("z^y", q) - 1.0 / 16.0).abs() < 1e-15);
        assert!(eval("x^y", q).is_nan(), "defined for x > 0 only");
        let e = Expr::parse("x^3").unwrap();
        assert!(e.ops.contains(&Op::Powi(3)));
        let e = Expr::parse("x^2.5").unwrap();
        assert!(e.ops.contains(&Op::Powf(2.5)));
    }

    #[test]
    fn error_unknown_variable() {
        let e = err("x + w");
        assert_eq!(e.column, 5);
        assert_eq!(e.message, "unknown variable `w`: expected x, y or z");
        assert_eq!(e.to_string(), "column 5: unknown variable `w`: expected x, y or z");
    }

    #[test]
    fn error_unknown_function() {
        let e = err("2 * tan(x)");
        assert_eq!(e.column, 5);
        assert_eq!(
            e.message,
            "unknown function `tan`: expected one of sqrt, abs, sin, cos, exp, min, max"
        );
        assert_eq!(err("sin x").column, 1, "known function without parentheses");
    }

    #[test]
    fn error_wrong_argument_count() {
        let e = err("1 + min(x)");
        assert_eq!(
            (e.column, e.message.as_str()),
            (5, "function `min` takes 2 arguments, found 1")
        );
        let e = err("sqrt(x, y)");
        assert_eq!(
            (e.column, e.message.as_str()),
            (1, "function `sqrt` takes 1 argument, found 2")
        );
    }

    #[test]
    fn error_unbalanced_parentheses() {
        let e = err("2 * (x + (y - 1)");
        assert_eq!(e.column, 5, "points at the unclosed `(`");
        assert!(e.message.contains("never closed"), "{e}");
        let e = err("(x + 1))");
        assert_eq!(e.column, 8);
        assert!(e.message.contains("without a matching"), "{e}");
        assert_eq!(err("max(x, y").column, 4);
        assert_eq!(err("()").column, 2, "empty parentheses: `)` where an operand belongs");
    }

    #[test]
    fn error_trailing_garbage() {
        let e = err("x + 1 y");
        assert_eq!(e.column, 7);
        assert_eq!(e.message, "unexpected `y` after the end of the expression");
        assert_eq!(err("x # 1").column, 3, "unknown character");
        assert_eq!(err("(x y)").column, 4);
    }

    #[test]
    fn error_missing_operand() {
        let e = err("x +");
        assert_eq!(e.column, 4, "points past the end");
        assert!(e.message.contains("found the end"), "{e}");
        assert_eq!(err("x * * y").column, 5);
    }

    #[test]
    fn error_empty_expression() {
        for s in ["", "   "] {
            let e = err(s);
            assert_eq!((e.column, e.message.as_str()), (1, "empty expression"));
        }
    }

    #[test]
    fn error_number_does_not_parse() {
        let e = err("x + 1.2.3");
        assert_eq!((e.column, e.message.as_str()), (5, "number `1.2.3` does not parse"));
        assert_eq!(err("2 * 1e").column, 5);
        assert_eq!(err(".").column, 1);
    }

    #[test]
    fn error_stack_too_deep() {
        // Right-nested sums need one stack value per level.
        let deep = |n: usize| format!("{}x{}", "(x + ".repeat(n), ")".repeat(n));
        assert!(Expr::parse(&deep(MAX_STACK - 1)).is_ok());
        let e = err(&deep(MAX_STACK));
        assert!(e.message.contains(&MAX_STACK.to_string()), "{e}");
        // The innermost `x`, the value that does not fit.
        assert_eq!(e.column, 5 * MAX_STACK + 1);
        // Left-nested sums stay shallow however long.
        assert!(Expr::parse(&vec!["x"; 200].join(" + ")).is_ok());
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        assert_eq!(err("é + w").column, 1, "unknown variable `é`");
        assert_eq!(err("(é) + w").column, 2);
        assert_eq!(err("1 + x ² ").column, 7);
    }

    /// Finite differences confirm the forward-mode gradient.
    #[test]
    fn gradient_matches_finite_differences() {
        let sources = [
            "x^2 + y^2 + z^2 - 1",
            "(x^2+y^2+z^2+4-0.25)^2 - 16*(x^2+z^2)",
            "sin(x*y) + cos(z) * exp(x/3)",
            "sqrt(x^2 + 1) / (y + 4) - abs(z)^1.5",
            "min(x, y) * max(y, z) + x^-2",
            "z^y + 2^x",
        ];
        let p = Vec3::new(0.7, -0.4, 1.3);
        for s in sources {
            let e = Expr::parse(s).unwrap();
            let (v, g) = e.eval_gradient(p);
            assert_eq!(v, e.eval(p), "{s}");
            for axis in 0..3 {
                let mut h = Vec3::ZERO;
                h[axis] = 1e-6;
                let fd = (e.eval(p + h) - e.eval(p - h)) / 2e-6;
                assert!(
                    (fd - g[axis]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{s}: {fd} vs {}",
                    g[axis]
                );
            }
        }
    }

    /// The interval slope holds the exact directional derivative at every
    /// point of the box.
    #[test]
    fn interval_slope_encloses_directional_derivative() {
        let sources = [
            "(x^2+y^2+z^2+4-0.25)^2 - 16*(x^2+z^2)",
            "sin(3*x) * cos(y - z) + exp(-x^2) - sqrt(abs(y) + 1)",
            "min(x, y^3) / (z^2 + 1) - max(x, -z)^2 + (x + 5)^0.7",
            "abs(x) + (z + 4)^y",
        ];
        let dir = Vec3::new(0.3, -1.7, 0.9);
        let mut rnd = uniform(5);
        for src in sources {
            let e = Expr::parse(src).unwrap();
            for _ in 0..500 {
                let lo = Vec3::new(rnd(), rnd(), rnd()) * 6.0 - 3.0;
                let w = rnd() * 0.5;
                let (v, d) = e.eval_interval_slope(
                    Interval::new(lo.x, lo.x + w),
                    Interval::new(lo.y, lo.y + w),
                    Interval::new(lo.z, lo.z + w),
                    dir,
                );
                let p = lo + Vec3::new(rnd(), rnd(), rnd()) * w;
                let (value, gradient) = e.eval_gradient(p);
                let slope = gradient.dot(dir);
                assert!(
                    value.is_nan() || v.contains(value),
                    "{src} at {p}: {value} not in {v:?}"
                );
                // Rounding of the dot product aside.
                let slack = 1e-12 * (1.0 + slope.abs());
                assert!(
                    slope.is_nan() || (d.lo <= slope + slack && slope - slack <= d.hi),
                    "{src} at {p}: {slope} not in {d:?}"
                );
            }
        }
    }

    /// Along a line, a polynomial expression's coefficients give the
    /// values `eval` computes on the line (to the rounding of both sums)
    /// and the directional derivative at the base point; the constant term
    /// is `eval`'s value there, bit for bit. Other expressions have none.
    #[test]
    fn polynomial_along_a_line_is_the_function() {
        let sources = [
            "(x^2+y^2+z^2+1.6^2-0.5^2)^2 - 4*1.6^2*(x^2+z^2)",
            "x^4 - 5*x^2 + y^4 - 5*y^2 + z^4 - 5*z^2 + 11.8",
            "x*y*z - 0.1 + 3 - (2*x - y)^3",
            "-(x - 1)^2 * (y + 2) + 4",
            "x^2 + y^2 + z^2 - 1",
            "3 * y - 2",
        ];
        let mut rnd = uniform(9);
        for src in sources {
            let e = Expr::parse(src).unwrap();
            // The same expression with every value replaced by its absolute
            // value bounds the sums' magnitudes (for the tolerance).
            let abs = Expr::parse(&src.replace('-', "+")).unwrap();
            for _ in 0..300 {
                let p = Vec3::new(rnd(), rnd(), rnd()) * 6.0 - 3.0;
                let dir = Vec3::new(rnd(), rnd(), rnd()) * 4.0 - 2.0;
                let c = e.polynomial_along(p, dir).expect(src);
                assert_eq!(c[0].to_bits(), e.eval(p).to_bits(), "{src} at {p}");
                let (_, g) = e.eval_gradient(p);
                let d = g.dot(dir);
                let scale = abs.eval(p.abs() + dir.abs());
                assert!((c[1] - d).abs() <= 1e-13 * scale, "{src}: {} against {d}", c[1]);
                for _ in 0..5 {
                    let s = rnd() * 2.0 - 1.0;
                    let horner = c.iter().rev().fold(0.0, |acc, &k| acc * s + k);
                    let v = e.eval(p + s * dir);
                    let bound = 1e-13 * abs.eval(p.abs() + dir.abs() * s.abs());
                    assert!(
                        (horner - v).abs() <= bound,
                        "{src}: {horner} against {v} (bound {bound})"
                    );
                }
            }
        }
        for src in ["sin(x) + y", "x^5 + y", "1 / x", "min(x^2, y)", "x^-2", "abs(x)"] {
            let e = Expr::parse(src).unwrap();
            assert!(e.polynomial_along(Vec3::splat(0.5), Vec3::X).is_none(), "{src}");
        }
        assert!(!Expr::parse("sqrt(x) + y").unwrap().has_mean_value_form());
        assert!(Expr::parse("sin(x) * abs(y) / z").unwrap().has_mean_value_form());
    }

    /// `source` compiled without shared `sin`/`cos` registers.
    fn unshared(source: &str) -> Expr {
        let tree = Parser {
            tokens: tokenize(source).unwrap(),
            pos: 0,
        }
        .parse_all()
        .unwrap();
        let mut c = Compiler::folding();
        c.emit(&tree).unwrap();
        Expr {
            total: !c.ops.iter().any(|op| matches!(op, Op::Sqrt | Op::Powf(_) | Op::Pow)),
            degree: None,
            registers: false,
            depth: c.max_depth,
            ops: c.ops,
            union: Vec::new(),
        }
    }

    /// A shared `SinCos` gives every evaluation the bits of the plain
    /// program: points, gradients, wide and narrow intervals, slopes and
    /// centred forms; arguments taken once, or only constant, are not
    /// shared, and at most `MAX_PAIRS` pairs are.
    #[test]
    fn shared_sin_cos_changes_no_bit() {
        let sources = [
            "sin(2*x)*cos(2*y) + sin(2*y)*cos(2*z) + sin(2*z)*cos(2*x)",
            "sin(sin(x)) + cos(sin(x)) * sin(x + y) - cos(x + y)",
            "cos(x) + cos(x) + sin(y)",
            "sin(x)*cos(x) + sin(y)*cos(y) + sin(z)*cos(z) + sin(x+y)*cos(x+y) + sin(y+z) + cos(y+z)",
        ];
        let mut rnd = uniform(3);
        let same = |a: Interval, b: Interval| a.lo.to_bits() == b.lo.to_bits() && a.hi.to_bits() == b.hi.to_bits();
        for src in sources {
            let (shared, plain) = (Expr::parse(src).unwrap(), unshared(src));
            assert!(shared.registers && shared.ops.len() < plain.ops.len(), "{src}");
            for _ in 0..2000 {
                let p = Vec3::new(rnd(), rnd(), rnd()) * 20.0 - 10.0;
                let dir = Vec3::new(rnd(), rnd(), rnd()) * 2.0 - 1.0;
                assert_eq!(shared.eval(p).to_bits(), plain.eval(p).to_bits(), "{src}");
                let (gs, gp) = (shared.eval_gradient(p), plain.eval_gradient(p));
                assert_eq!(gs.0.to_bits(), gp.0.to_bits(), "{src}");
                assert_eq!(
                    gs.1.to_array().map(f64::to_bits),
                    gp.1.to_array().map(f64::to_bits),
                    "{src}"
                );
                let w = [1e-12, 1e-6, 0.1, 3.0][(rnd() * 4.0) as usize];
                let b = [0, 1, 2].map(|k| Interval::new(p[k], p[k] + w * rnd()));
                let c = [0, 1, 2].map(|k| Interval::new(p[k], p[k] + 1e-13));
                assert!(
                    same(
                        shared.eval_interval(b[0], b[1], b[2]),
                        plain.eval_interval(b[0], b[1], b[2])
                    ),
                    "{src}"
                );
                let (s1, s2) = (
                    shared.eval_interval_slope(b[0], b[1], b[2], dir),
                    plain.eval_interval_slope(b[0], b[1], b[2], dir),
                );
                assert!(same(s1.0, s2.0) && same(s1.1, s2.1), "{src}");
                let (c1, c2) = (
                    shared.eval_centred(b[0], b[1], b[2], c, dir),
                    plain.eval_centred(b[0], b[1], b[2], c, dir),
                );
                assert!(same(c1.0, c2.0) && same(c1.1, c2.1) && same(c1.2, c2.2), "{src}");
            }
        }
        let count = |e: &Expr| e.ops.iter().filter(|op| matches!(op, Op::SinCos { .. })).count();
        assert_eq!(count(&Expr::parse("sin(x) + cos(y) + sin(2) * cos(2)").unwrap()), 0);
        assert_eq!(count(&Expr::parse(sources[3]).unwrap()), MAX_PAIRS);
    }

    /// Constant subtrees are folded and constant operands fused, giving
    /// the values of the unfolded program.
    #[test]
    fn constants_fold() {
        let e = Expr::parse("4*1.6^2*(x - 2) + (1 + 2) - 3*y").unwrap();
        assert!(!e.ops.iter().any(|op| matches!(op, Op::Powi(_))), "{:?}", e.ops);
        assert!(e.ops.contains(&Op::Scale(4.0 * 1.6f64.powi(2))), "{:?}", e.ops);
        let p = Vec3::new(0.3, -1.7, 2.0);
        assert_eq!(e.eval(p), 4.0 * 1.6f64.powi(2) * (0.3 - 2.0) + 3.0 - 3.0 * -1.7);
        assert_eq!(eval("2 - x", p), 2.0 - 0.3);
        assert_eq!(eval("x - 2", p), 0.3 - 2.0);
    }

    proptest! {
        /// The interval evaluation encloses the scalar one at every point of
        /// the box, for expressions using every operation.
        #[test]
        fn interval_encloses_scalar(x0 in -3.0..3.0f64, y0 in -3.0..3.0f64, z0 in -3.0..3.0f64,
                                    w in 0.0..2.0f64, s in 0.0..=1.0f64, t in 0.0..=1.0f64, u in 0.0..=1.0f64) {
            let sources = [
                "(x^2+y^2+z^2+4-0.25)^2 - 16*(x^2+z^2)",
                "sin(3*x) * cos(y - z) + exp(-x^2) - sqrt(abs(y))",
                "min(x, y^3) / (z^2 + 1) - max(x, -z)^2 + x^0.7",
                "abs(x)^y + 2^z - pi",
            ];
            let boxed = [x0, y0, z0].map(|lo| Interval::new(lo, lo + w));
            let p = Vec3::new(x0 + s * w, y0 + t * w, z0 + u * w).min(Vec3::new(x0, y0, z0) + w);
            for src in sources {
                let e = Expr::parse(src).unwrap();
                let v = e.eval(p);
                let range = e.eval_interval(boxed[0], boxed[1], boxed[2]);
                prop_assert!(v.is_nan() || range.contains(v), "{src} at {p}: {v} not in {range:?}");
            }
        }
    }
}
