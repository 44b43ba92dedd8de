//! The campaign grid: its axes and the one coordinate type, [`GridPoint`], that the job graph,
//! the store's rows and filters, and the analysis all use.
//!
//! **The one list of the axes** is [`with_axes!`]'s: one line per axis, in the order of a
//! plan's loops (outermost first). From it come the [`Axis`] enum and its names, the set of
//! axes [`Axes`], and [`GridPoint`]'s fields. The field's name is the quantity's one name: the
//! campaign table's key of its grid, the store's column, the `--where` filter's field and the
//! Rust field (docs/architecture.md, "Adding a grid axis").

use serde::Serialize;

/// Calls `$m!` with the axes, one `Variant field "symbol" "meaning (units)"` per line, in
/// the order of a plan's loops (outermost first). Adding an axis is adding a line here (and a
/// column to the store, and the grid to the protocols that span it).
macro_rules! with_axes {
    ($m:ident) => {
        $m! {
            Offset dphi "δφ" "The offset `δφ = φ − φJ` from the jamming point (dimensionless).";
            Frequency omega "ω" "The angular frequency `ω` of an oscillation (units `1/t0`, `t0 = ζ D_S²/ε`).";
            Strain gamma "γ" "The shear strain `γ`: a step's strain, an oscillation's amplitude `γ0` (dimensionless).";
        }
    };
}

macro_rules! define_axes {
    ($($variant:ident $field:ident $symbol:literal $meaning:literal;)*) => {
        /// An axis of a campaign grid.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Axis {
            $(#[doc = $meaning] $variant,)*
        }

        impl Axis {
            /// Every axis, in the order of a plan's loops (outermost first).
            pub const ALL: [Axis; [$(stringify!($variant)),*].len()] = [$(Axis::$variant),*];

            /// Its one name: the table key of its grid, the store's column, the `--where`
            /// field and [`GridPoint`]'s field.
            pub const fn field(self) -> &'static str {
                match self {
                    $(Axis::$variant => stringify!($field),)*
                }
            }

            /// Its symbol in the paper.
            pub const fn symbol(self) -> &'static str {
                match self {
                    $(Axis::$variant => $symbol,)*
                }
            }

            /// The axis named `field` ([`Axis::field`]).
            pub fn from_field(field: &str) -> Option<Axis> {
                Axis::ALL.into_iter().find(|a| a.field() == field)
            }
        }

        /// Where a job sits in its campaign's grid: one coordinate per [`Axis`], each present
        /// only on the axes of its protocol ([`crate::protocol::CampaignRole::AXES`]).
        #[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
        pub struct GridPoint {
            $(#[doc = $meaning] pub $field: Option<f64>,)*
        }

        impl GridPoint {
            /// The coordinate on `axis`.
            pub const fn get(&self, axis: Axis) -> Option<f64> {
                match axis {
                    $(Axis::$variant => self.$field,)*
                }
            }

            /// The coordinate on `axis`, to set.
            pub fn get_mut(&mut self, axis: Axis) -> &mut Option<f64> {
                match axis {
                    $(Axis::$variant => &mut self.$field,)*
                }
            }
        }
    };
}

with_axes!(define_axes);

/// A set of axes: those a protocol's grid spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Axes(u32);

impl Axes {
    /// No axis: one job per seed.
    pub const NONE: Axes = Axes(0);
    /// `δφ`.
    pub const OFFSET: Axes = Axes::NONE.with(Axis::Offset);
    /// `δφ × γ`.
    pub const OFFSET_STRAIN: Axes = Axes::OFFSET.with(Axis::Strain);
    /// `δφ × ω × γ`.
    pub const OFFSET_FREQUENCY_STRAIN: Axes = Axes::OFFSET_STRAIN.with(Axis::Frequency);

    /// These and `axis`.
    pub const fn with(self, axis: Axis) -> Axes {
        Axes(self.0 | 1 << axis as u32)
    }

    /// These but `axis`.
    pub const fn without(self, axis: Axis) -> Axes {
        Axes(self.0 & !(1 << axis as u32))
    }

    /// Whether `axis` is one of them.
    pub const fn has(self, axis: Axis) -> bool {
        self.0 & 1 << axis as u32 != 0
    }

    /// Those of `self` that `other` has too.
    pub const fn and(self, other: Axes) -> Axes {
        Axes(self.0 & other.0)
    }

    /// Them, in [`Axis::ALL`]'s order.
    pub fn iter(self) -> impl Iterator<Item = Axis> {
        Axis::ALL.into_iter().filter(move |&a| self.has(a))
    }
}

impl GridPoint {
    /// The point with the coordinate `value` on `axis` and the others of `self`.
    pub fn with(mut self, axis: Axis, value: Option<f64>) -> GridPoint {
        *self.get_mut(axis) = value;
        self
    }

    /// Its coordinates, one per axis in [`Axis::ALL`]'s order.
    pub fn coordinates(self) -> impl Iterator<Item = (Axis, Option<f64>)> {
        Axis::ALL.into_iter().map(move |a| (a, self.get(a)))
    }

    /// The point with only the coordinates on `axes` (the input's point of a job).
    pub fn project(self, axes: Axes) -> GridPoint {
        let mut p = GridPoint::default();
        for a in axes.iter() {
            *p.get_mut(a) = self.get(a);
        }
        p
    }

    /// The coordinates' bits: equal points, equal keys (`-0.0` and `0.0` differ, as in job keys).
    pub fn bits(self) -> [Option<u64>; Axis::ALL.len()] {
        Axis::ALL.map(|a| self.get(a).map(f64::to_bits))
    }

    /// Whether every coordinate `filter` has matches `self`'s within a relative `1e-9` (a
    /// campaign's `1e-4` and a user's `0.0001`); a coordinate `filter` lacks matches anything.
    pub fn matches(self, filter: GridPoint) -> bool {
        self.coordinates().all(|(a, v)| match (filter.get(a), v) {
            (None, _) => true,
            (Some(f), Some(v)) => (v - f).abs() <= 1e-9 * f.abs(),
            (Some(_), None) => false,
        })
    }

    /// The point's coordinates for a person, those it has only: `δφ=0.01 γ=1e-6`.
    pub fn describe(self) -> String {
        self.coordinates().filter_map(|(a, v)| v.map(|v| format!("{}={v}", a.symbol()))).collect::<Vec<_>>().join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_name_and_one_field_per_axis() {
        assert_eq!(Axis::ALL.map(Axis::field), ["dphi", "omega", "gamma"]);
        assert_eq!(Axis::ALL.map(Axis::symbol), ["δφ", "ω", "γ"]);
        for a in Axis::ALL {
            assert_eq!(Axis::from_field(a.field()), Some(a));
            let p = GridPoint::default().with(a, Some(2.0));
            assert_eq!(p.get(a), Some(2.0));
            assert_eq!(p.coordinates().filter(|c| c.1.is_some()).count(), 1);
            let json = serde_json::to_value(p).unwrap();
            assert_eq!(json[a.field()], 2.0, "the serialized name is the field");
        }
        assert_eq!(Axis::from_field("amplitude"), None);
    }

    #[test]
    fn projections_keep_the_axes_named() {
        let p = GridPoint { dphi: Some(1e-3), omega: Some(1e-2), gamma: Some(1e-4) };
        assert_eq!(p.project(Axes::OFFSET_STRAIN), GridPoint { omega: None, ..p });
        assert_eq!(p.project(Axes::NONE), GridPoint::default());
        assert_eq!(p.project(Axes::OFFSET_FREQUENCY_STRAIN), p);
        assert_eq!(Axes::OFFSET_STRAIN.iter().collect::<Vec<_>>(), [Axis::Offset, Axis::Strain]);
        assert!(Axes::OFFSET_STRAIN.and(Axes::OFFSET).has(Axis::Offset));
        assert!(!Axes::OFFSET_STRAIN.and(Axes::OFFSET).has(Axis::Strain));
        assert_eq!(p.describe(), "δφ=0.001 ω=0.01 γ=0.0001");
        assert_ne!(GridPoint { dphi: Some(-0.0), ..p }.bits(), GridPoint { dphi: Some(0.0), ..p }.bits());
    }

    #[test]
    fn filters_match_within_a_relative_tolerance() {
        let p = GridPoint { dphi: Some(1e-4), gamma: Some(1e-2), ..GridPoint::default() };
        assert!(p.matches(GridPoint::default()));
        assert!(p.matches(GridPoint { dphi: Some(0.0001 * (1.0 + 1e-12)), ..GridPoint::default() }));
        assert!(!p.matches(GridPoint { dphi: Some(1.1e-4), ..GridPoint::default() }));
        assert!(!p.matches(GridPoint { omega: Some(1.0), ..GridPoint::default() }), "no ω: no match");
    }
}
