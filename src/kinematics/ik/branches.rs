//! What the closed-form families share: eight branches named by three binary choices,
//! solutions on the stack in branch order, and the reason each absent branch is absent.
//!
//! A family names its three choices (e.g. shoulder front/back, wrist, elbow); branch `i` of
//! the canonical order takes the first value of choice `k` when bit `2 − k` of `i` is 0, so
//! the order is the first choice's first value before its second, then the second choice's,
//! then the third's.

use std::fmt;

use super::BranchLabels;

/// A length in an absent branch's reason, written as `{:.4}` writes it, without the cost of
/// exact decimal expansion (most of a reason's time, and batches write thousands).
#[derive(Debug, Clone, Copy)]
pub struct Fixed4(pub f64);

impl fmt::Display for Fixed4 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        // x·1e4 is within 1e-6 of the exact product below 1e6, so away from a tie its
        // rounding is the exact value's.
        let scaled = x * 1e4;
        let rounded = scaled.round();
        if x.abs() < 1e6 && (scaled - rounded).abs() < 0.5 - 1e-5 {
            let units = rounded.abs() as u64;
            let sign = if x.is_sign_negative() { "-" } else { "" };
            write!(f, "{sign}{}.{:04}", units / 10_000, units % 10_000)
        } else {
            write!(f, "{x:.4}")
        }
    }
}

/// The wire labels of the eight branches of a family, in the canonical order.
pub type LabelTable = [[(&'static str, &'static str); 3]; 8];

/// The label table of a family whose choices are `(label, first value, second value)`.
pub const fn label_table(choices: [(&'static str, &'static str, &'static str); 3]) -> LabelTable {
    let mut table = [[("", ""); 3]; 8];
    let mut i = 0;
    while i < 8 {
        let mut k = 0;
        while k < 3 {
            let (label, first, second) = choices[k];
            table[i][k] = (label, if i & (4 >> k) == 0 { first } else { second });
            k += 1;
        }
        i += 1;
    }
    table
}

/// A branch as its three choices, `true` for each choice's first value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Choices(pub [bool; 3]);

impl Choices {
    /// Position in the canonical order.
    pub fn index(self) -> usize {
        let [a, b, c] = self.0;
        usize::from(!a) * 4 + usize::from(!b) * 2 + usize::from(!c)
    }

    /// The branch at `index` of the canonical order.
    pub fn from_index(index: usize) -> Choices {
        Choices([index & 4 == 0, index & 2 == 0, index & 1 == 0])
    }
}

/// The canonical index of `labels` in `table` (8 for labels not in it).
pub fn index_of_labels(table: &LabelTable, labels: BranchLabels) -> usize {
    table
        .iter()
        .position(|l| std::ptr::eq(l.as_slice(), labels) || l.as_slice() == labels)
        .unwrap_or(table.len())
}

/// A singular configuration of a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Singularity {
    /// The shoulder branches coincide, or the wrist centre is on axis 1 and q1 is free.
    Shoulder,
    /// The wrist's first and last axes are aligned: their angles are free up to a sum.
    Wrist,
    /// Full stretch or full fold: the elbow branches coincide.
    Elbow,
}

impl Singularity {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Singularity::Shoulder => "shoulder",
            Singularity::Wrist => "wrist",
            Singularity::Elbow => "elbow",
        }
    }
}

/// One closed-form solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawSolution {
    /// Joint values in (−π, π], base to tip.
    pub q: [f64; 6],
    pub branch: Choices,
    pub singular: Option<Singularity>,
}

/// Up to eight solutions, on the stack, and why the other branches are absent.
#[derive(Debug, Clone, Copy)]
pub struct Solutions<A> {
    items: [RawSolution; 8],
    len: usize,
    /// Per branch (by [`Choices::index`]): why it is absent, when it is.
    absent: [Option<A>; 8],
}

impl<A: Copy> Default for Solutions<A> {
    fn default() -> Self {
        let empty = RawSolution {
            q: [0.0; 6],
            branch: Choices::default(),
            singular: None,
        };
        Solutions {
            items: [empty; 8],
            len: 0,
            absent: [None; 8],
        }
    }
}

impl<A: Copy> Solutions<A> {
    /// The solutions found.
    pub fn as_slice(&self) -> &[RawSolution] {
        &self.items[..self.len]
    }

    /// The absent branches, in canonical order, with the reason for each.
    pub fn absent(&self) -> impl Iterator<Item = (Choices, A)> + '_ {
        // One pass over the solutions, not one per branch: every closed-form answer asks.
        let present = self.as_slice().iter().fold(0u8, |bits, s| bits | 1 << s.branch.index());
        (0..8).filter_map(move |i| {
            let present = present & (1 << i) != 0;
            match self.absent[i] {
                Some(a) if !present => Some((Choices::from_index(i), a)),
                _ => None,
            }
        })
    }

    /// When there is no solution at all: the reason of the first absent branch.
    pub fn unreachable(&self) -> Option<A> {
        if self.len > 0 {
            return None;
        }
        self.absent.iter().flatten().next().copied()
    }

    /// Marks every branch that matches the given choices (`None` matches both values) as
    /// absent for `why`, unless a reason is already recorded.
    pub fn mark_absent(&mut self, choices: [Option<bool>; 3], why: A) {
        for i in 0..8 {
            let b = Choices::from_index(i).0;
            let matches = (0..3).all(|k| choices[k].is_none_or(|c| c == b[k]));
            if matches && self.absent[i].is_none() {
                self.absent[i] = Some(why);
            }
        }
    }

    /// Adds a solution (beyond eight, it is dropped).
    pub fn push(&mut self, s: RawSolution) {
        if self.len < self.items.len() {
            self.items[self.len] = s;
            self.len += 1;
        }
    }

    /// Puts the solutions in branch order (stable).
    pub fn sort(&mut self) {
        // At most eight items with keys 0 to 7: a counting sort, each key computed once and
        // each item moved once, rather than swapped along an insertion sort.
        let mut keys = [0usize; 8];
        let mut starts = [0usize; 9];
        for (key, s) in keys.iter_mut().zip(self.as_slice()) {
            *key = s.branch.index();
            starts[*key + 1] += 1;
        }
        if keys[..self.len].is_sorted() {
            return;
        }
        for k in 1..starts.len() {
            starts[k] += starts[k - 1];
        }
        let mut sorted = self.items;
        for (&key, s) in keys.iter().zip(&self.items[..self.len]) {
            sorted[starts[key]] = *s;
            starts[key] += 1;
        }
        self.items = sorted;
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fixed4_writes_what_format_writes(
            x in prop_oneof![-2.0f64..2.0, -1e7f64..1e7, (-40_000i64..40_000).prop_map(|n| n as f64 / 1e4 + 5e-5)],
        ) {
            prop_assert_eq!(super::Fixed4(x).to_string(), format!("{x:.4}"));
        }
    }

    #[test]
    fn fixed4_at_ties_signs_and_extremes() {
        for x in [
            0.0,
            -0.0,
            5e-5,
            -5e-5,
            1.5e-5,
            -1e-9,
            0.00015,
            0.12345,
            2.71825,
            9999.99995,
            999_999.999_95,
            1e6,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::MIN_POSITIVE,
        ] {
            assert_eq!(super::Fixed4(x).to_string(), format!("{x:.4}"), "{x:e}");
        }
    }

    use super::*;

    #[test]
    fn the_table_follows_the_index() {
        const T: LabelTable = label_table([("a", "a1", "a2"), ("b", "b1", "b2"), ("c", "c1", "c2")]);
        assert_eq!(T[0], [("a", "a1"), ("b", "b1"), ("c", "c1")]);
        assert_eq!(T[1], [("a", "a1"), ("b", "b1"), ("c", "c2")]);
        assert_eq!(T[6], [("a", "a2"), ("b", "b2"), ("c", "c1")]);
        for (i, labels) in T.iter().enumerate() {
            assert_eq!(Choices::from_index(i).index(), i);
            let c = Choices::from_index(i).0;
            for (k, (_, value)) in labels.iter().enumerate() {
                assert_eq!(value.ends_with('1'), c[k]);
            }
            assert_eq!(index_of_labels(&T, labels), i);
        }
    }

    /// A branch is absent when it was marked so and no solution has it; reasons keep the
    /// first one recorded; the order is the index's.
    #[test]
    fn absent_branches_are_those_marked_and_not_found() {
        let mut solutions = Solutions::<&str>::default();
        for index in [5, 0] {
            solutions.push(RawSolution {
                q: [0.0; 6],
                branch: Choices::from_index(index),
                singular: None,
            });
        }
        solutions.mark_absent([Some(false), None, None], "far");
        solutions.mark_absent([None, None, None], "any");
        let absent: Vec<(usize, &str)> = solutions.absent().map(|(c, why)| (c.index(), why)).collect();
        assert_eq!(
            absent,
            [(1, "any"), (2, "any"), (3, "any"), (4, "far"), (6, "far"), (7, "far")]
        );
        assert_eq!(solutions.unreachable(), None);
    }

    proptest! {
        /// Sorting puts solutions in branch order and keeps the order of equal branches (a
        /// degenerate solve can give two of one branch), as a stable sort does.
        #[test]
        fn sorting_is_a_stable_sort_by_branch(branches in proptest::collection::vec(0usize..8, 0..=8)) {
            let mut solutions = Solutions::<()>::default();
            for (n, &index) in branches.iter().enumerate() {
                solutions.push(RawSolution {
                    q: [n as f64; 6],
                    branch: Choices::from_index(index),
                    singular: None,
                });
            }
            let mut expected: Vec<RawSolution> = solutions.as_slice().to_vec();
            expected.sort_by_key(|s| s.branch.index());
            solutions.sort();
            prop_assert_eq!(solutions.as_slice(), &expected[..]);
        }
    }
}
