//! A protocol's table in a campaign file, as written: its grids (explicit lists or log ranges,
//! `crate::engine::campaign` expands and checks them) and integers as the file wrote them.
//! Each protocol's [`crate::protocol::CampaignRole::Table`] is a serde struct of these and of
//! optional overrides of its parameters' defaults.

pub use super::grid::Axis;
use super::parameters::Range;
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use std::fmt;

/// A log-spaced range `{ from, to, per_decade }`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogRange {
    /// First point (non-zero).
    pub from: f64,
    /// Last point (same sign, `|to| ≥ |from|`).
    pub to: f64,
    /// Points per decade, 1 … 100.
    pub per_decade: i64,
}

/// One element of a grid list.
#[derive(Clone, Debug, PartialEq)]
pub enum GridItem {
    /// An explicit value.
    Value(f64),
    /// A log range.
    Range(LogRange),
}

/// A grid as written: a list of values and ranges (a lone range or value is a one-item list).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Grid(pub Vec<GridItem>);

struct GridVisitor;

impl<'de> Visitor<'de> for GridVisitor {
    type Value = Grid;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number, a list of numbers, or a log range { from, to, per_decade }")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Grid, E> {
        Ok(Grid(vec![GridItem::Value(v)]))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Grid, E> {
        Ok(Grid(vec![GridItem::Value(v as f64)]))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Grid, E> {
        Ok(Grid(vec![GridItem::Value(v as f64)]))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Grid, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element::<ItemWrapper>()? {
            items.push(item.0);
        }
        Ok(Grid(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Grid, A::Error> {
        let r = LogRange::deserialize(de::value::MapAccessDeserializer::new(map))?;
        Ok(Grid(vec![GridItem::Range(r)]))
    }
}

impl<'de> Deserialize<'de> for Grid {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(GridVisitor)
    }
}

struct ItemWrapper(GridItem);

impl<'de> Deserialize<'de> for ItemWrapper {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ItemWrapper;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a log range { from, to, per_decade }")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<ItemWrapper, E> {
                Ok(ItemWrapper(GridItem::Value(v)))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<ItemWrapper, E> {
                Ok(ItemWrapper(GridItem::Value(v as f64)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<ItemWrapper, E> {
                Ok(ItemWrapper(GridItem::Value(v as f64)))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ItemWrapper, A::Error> {
                let r = LogRange::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(ItemWrapper(GridItem::Range(r)))
            }
        }
        d.deserialize_any(V)
    }
}

/// One grid of a table: its axis, the grid as written and the range of its points.
#[derive(Clone, Copy, Debug)]
pub struct TableGrid<'a> {
    /// Which axis.
    pub axis: Axis,
    /// As written.
    pub grid: &'a Grid,
    /// Where every point must lie.
    pub range: Range,
}

/// An integer of the file as an unsigned field: negative values become 0 (below every
/// integer range of the protocols, so refused; the error shows the value the file wrote, from
/// [`crate::protocol::CampaignRole::written_integers`]).
pub fn saturating_u64(v: i64) -> u64 {
    u64::try_from(v).unwrap_or(0)
}

/// As [`saturating_u64`], and values past `u32::MAX` become `u32::MAX` (above every range).
pub fn saturating_u32(v: i64) -> u32 {
    u32::try_from(v).unwrap_or(if v < 0 { 0 } else { u32::MAX })
}
