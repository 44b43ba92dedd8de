//! Extended XYZ files (as ASE's `ase.io.read` and OVITO read them) of one or more 2D
//! configurations, one frame each.
//!
//! Written, per frame:
//! ```text
//! 32
//! Lattice="6.1 0.0 0.0 0.075 6.1 0.0 0.0 0.0 1.0" Properties=species:S:1:pos:R:3:radius:R:1:type:I:1 pbc="T T F" shear_strain=0.0123 alpha=2.0 epsilon=1.0 frame=relaxed
//! H 0.52 3.1 0.0 0.5 1
//! He 4.2 1.7 0.0 0.7 2
//! …
//! ```
//! The cell's vectors are the rows of `Lattice`: `a = (L, 0, 0)`, `b = (xy, L, 0)` with the
//! Lees-Edwards offset `xy = (γ − round γ) L ∈ [−L/2, L/2]` (the periodic image above the box is
//! shifted by `b`, as in jamrheo, whose positive `γ` moves the top in +x; the same tilt as a
//! LAMMPS data file, [`super::lammps`]), and `c = (0, 0, 1)`, not periodic (`pbc="T T F"`):
//! the 2D box as a slab one `D_S` thick. `radius` is `D/2`; `type` is the size class (the
//! distinct diameters ascending, 1 the smallest) and `species` an element symbol for it
//! (`H`, `He`, `Li`, … as ASE needs a chemical symbol; `X` past the 18th class), so OVITO
//! colours the classes apart. Positions are wrapped into the square `[0, L)²`, `z = 0`.
//!
//! Read back: the comment line's `Lattice` must have that shape (a square box, tilt only in
//! `b`'s x), `Properties` must have `pos:R:3` (or `pos:R:2`) and `radius:R:1` (other
//! columns are skipped), `z = 0`; `γ` is the frame's `shear_strain` when it agrees with the
//! tilt modulo L, else an error, and `xy / L` without it. Frames may have different `N`.

use std::path::Path;

use super::text::{key_values, metadata_of, number, size_classes, strain_of_tilt, Ctx, Frame, TextFileError};
use super::text::{FRAME, SHEAR_STRAIN};
use crate::kernel::{Configuration, LeesEdwardsBox};

const FORMAT: &str = "extended XYZ";

/// Element symbols of the size classes 1, 2, … (`X` after these).
const SPECIES: [&str; 18] =
    ["H", "He", "Li", "Be", "B", "C", "N", "O", "F", "Ne", "Na", "Mg", "Al", "Si", "P", "S", "Cl", "Ar"];

/// The `Properties` of the files written.
pub const PROPERTIES: &str = "species:S:1:pos:R:3:radius:R:1:type:I:1";

/// The text of an extended XYZ file with one frame per entry of `frames`.
pub fn to_string(frames: &[Frame]) -> String {
    let mut s = String::new();
    for f in frames {
        let cfg = &f.configuration;
        let l = number(cfg.cell.length());
        let xy = number(cfg.cell.image_offset());
        s.push_str(&format!("{}\n", cfg.len()));
        s.push_str(&format!(
            "Lattice=\"{l} 0.0 0.0 {xy} {l} 0.0 0.0 0.0 1.0\" Properties={PROPERTIES} pbc=\"T T F\" {SHEAR_STRAIN}={}",
            number(cfg.cell.strain())
        ));
        for (key, value) in f.metadata.words() {
            s.push_str(&format!(" {key}={value}"));
        }
        if let Some(name) = &f.name {
            s.push_str(&format!(" {FRAME}={}", quoted(name)));
        }
        s.push('\n');
        let (_, class) = size_classes(&cfg.diameters);
        for (j, (p, d)) in cfg.positions.iter().zip(&cfg.diameters).enumerate() {
            let species = SPECIES.get(class[j] - 1).copied().unwrap_or("X");
            s.push_str(&format!("{species} {} {} 0.0 {} {}\n", number(p[0]), number(p[1]), number(0.5 * d), class[j]));
        }
    }
    s
}

/// A value as a comment-line word: quoted where it holds a space, a quote or `=`.
fn quoted(v: &str) -> String {
    if !v.is_empty() && !v.contains(|c: char| c.is_whitespace() || c == '"' || c == '=' || c == '\\') {
        return v.to_string();
    }
    format!("\"{}\"", v.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Writes `frames` as an extended XYZ file, replacing `path` atomically.
///
/// # Errors
/// A [`TextFileError`] when the file cannot be written (its previous contents are then kept).
pub fn write_xyz(path: &Path, frames: &[Frame]) -> Result<(), TextFileError> {
    Ctx { format: FORMAT, path }.write(&to_string(frames))
}

/// Reads every frame of an extended XYZ file (format above).
///
/// # Errors
/// A [`TextFileError`] naming the line and the field for every input it cannot take.
pub fn read_xyz(path: &Path) -> Result<Vec<Frame>, TextFileError> {
    let ctx = Ctx { format: FORMAT, path };
    parse_with(ctx, &ctx.read()?)
}

/// Parses the text of an extended XYZ file, as if read from `path`.
///
/// # Errors
/// As [`read_xyz`].
pub fn parse(text: &str, path: &Path) -> Result<Vec<Frame>, TextFileError> {
    parse_with(Ctx { format: FORMAT, path }, text)
}

/// The columns of `Properties` that a configuration needs: the first field of `pos`, its
/// component count, and the field of `radius`; and the fields of a row.
struct Columns {
    pos: usize,
    dims: usize,
    radius: usize,
    fields: usize,
}

fn columns(ctx: Ctx, n: usize, properties: &str) -> Result<Columns, TextFileError> {
    let parts: Vec<&str> = properties.split(':').collect();
    if !parts.len().is_multiple_of(3) {
        return Err(ctx.at(n, format!("Properties = {properties:?} is not a list of name:type:count")));
    }
    let (mut pos, mut radius, mut at) = (None, None, 0usize);
    for p in parts.chunks(3) {
        let count: usize = match p[2].parse() {
            Ok(c) if c >= 1 => c,
            _ => return Err(ctx.at(n, format!("Properties: {} has count {:?} (must be >= 1)", p[0], p[2]))),
        };
        if !["S", "R", "I", "L"].contains(&p[1]) {
            return Err(ctx.at(n, format!("Properties: {} has type {:?} (must be S, R, I or L)", p[0], p[1])));
        }
        match (p[0], p[1], count) {
            ("pos", "R", 2 | 3) => pos = Some((at, count)),
            ("pos", ..) => return Err(ctx.at(n, format!("Properties: pos is {}:{} (must be R:3 or R:2)", p[1], p[2]))),
            ("radius", "R", 1) => radius = Some(at),
            ("radius", ..) => return Err(ctx.at(n, format!("Properties: radius is {}:{} (must be R:1)", p[1], p[2]))),
            _ => {}
        }
        at += count;
    }
    let (pos, dims) = pos.ok_or_else(|| ctx.at(n, "Properties has no pos column"))?;
    let radius = radius.ok_or_else(|| ctx.at(n, "Properties has no radius column (the diameters are 2 × radius)"))?;
    Ok(Columns { pos, dims, radius, fields: at })
}

/// The box side and tilt of a `Lattice` value.
fn lattice(ctx: Ctx, n: usize, value: &str) -> Result<(f64, f64), TextFileError> {
    let words: Vec<&str> = value.split_whitespace().collect();
    if words.len() != 9 {
        return Err(ctx.at(n, format!("Lattice has {} numbers (must be 9: the cell vectors a, b, c)", words.len())));
    }
    let mut v = [0.0; 9];
    for (i, w) in words.iter().enumerate() {
        v[i] = ctx.real(n, &format!("Lattice entry {}", i + 1), w)?;
    }
    let l = v[0];
    if l <= 0.0 {
        return Err(ctx.at(n, format!("Lattice: a = ({}, …) must have a positive x", number(l))));
    }
    let square = v[1] == 0.0 && v[2] == 0.0 && (v[4] - l).abs() <= 1e-12 * l && v[5] == 0.0;
    let slab = v[6] == 0.0 && v[7] == 0.0 && v[8] > 0.0;
    if !(square && slab) {
        return Err(ctx.at(
            n,
            format!(
                "Lattice = {value:?} is not a sheared square box (must be a = (L, 0, 0), b = (xy, L, 0), \
                 c = (0, 0, c) with c > 0)"
            ),
        ));
    }
    Ok((l, v[3]))
}

fn parse_with(ctx: Ctx, text: &str) -> Result<Vec<Frame>, TextFileError> {
    let lines: Vec<&str> = text.lines().collect();
    let mut frames = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim().is_empty() {
            i += 1;
            continue;
        }
        let count_line = i + 1;
        let n_atoms: usize = ctx.integer(count_line, "atom count", lines[i].trim())?;
        if n_atoms == 0 {
            return Err(ctx.at(count_line, "atom count = 0: a configuration needs at least one atom"));
        }
        let comment_line = i + 2;
        let comment = lines.get(i + 1).ok_or_else(|| ctx.at(comment_line, "the comment line is missing"))?;
        let words = key_values(comment).map_err(|e| ctx.at(comment_line, e))?;
        let get = |key: &str| words.iter().find(|(k, _)| k.eq_ignore_ascii_case(key)).map(|(_, v)| v.as_str());
        let lattice_value = get("Lattice").ok_or_else(|| ctx.at(comment_line, "Lattice is missing (the box)"))?;
        let (length, tilt) = lattice(ctx, comment_line, lattice_value)?;
        let properties = get("Properties").unwrap_or("species:S:1:pos:R:3");
        let cols = columns(ctx, comment_line, properties)?;
        let (metadata, stated, name) = metadata_of(&words).map_err(|e| ctx.at(comment_line, e))?;
        let strain = strain_of_tilt(tilt, length, stated).map_err(|e| ctx.at(comment_line, e))?;

        let mut positions = Vec::with_capacity(n_atoms);
        let mut diameters = Vec::with_capacity(n_atoms);
        for j in 0..n_atoms {
            let n = i + 3 + j;
            let row = lines.get(n - 1).ok_or_else(|| {
                ctx.at(0, format!("the frame at line {count_line} has {j} atom rows (its count says {n_atoms})"))
            })?;
            let w: Vec<&str> = row.split_whitespace().collect();
            if w.len() != cols.fields {
                return Err(ctx.at(n, format!("{} fields (Properties = {properties} has {})", w.len(), cols.fields)));
            }
            let x = ctx.real(n, "x", w[cols.pos])?;
            let y = ctx.real(n, "y", w[cols.pos + 1])?;
            if cols.dims == 3 {
                let z = ctx.real(n, "z", w[cols.pos + 2])?;
                if z != 0.0 {
                    return Err(ctx.at(n, format!("z = {}: a 2D configuration has z = 0", w[cols.pos + 2])));
                }
            }
            let r = ctx.real(n, "radius", w[cols.radius])?;
            if r <= 0.0 {
                return Err(ctx.at(n, format!("radius = {} must be > 0", w[cols.radius])));
            }
            positions.push([x, y]);
            diameters.push(2.0 * r);
        }
        let configuration = Configuration::new(positions, diameters, LeesEdwardsBox::new(length, strain));
        frames.push(Frame { configuration, name, metadata });
        i += 2 + n_atoms;
    }
    if frames.is_empty() {
        return Err(ctx.at(0, "the file has no frame"));
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::text::Metadata;

    fn frames() -> Vec<Frame> {
        let a = Configuration::new(
            vec![[0.5, 0.25], [2.0, 1.5], [3.5, 4.0]],
            vec![1.0, 1.4, 1.0],
            LeesEdwardsBox::new(4.5, -0.3),
        );
        let mut b = a.clone();
        b.shear_affinely(0.01);
        vec![
            Frame { configuration: a, name: Some("post step".into()), metadata: Metadata::default() },
            Frame {
                configuration: b,
                name: Some("relaxed".into()),
                metadata: Metadata { alpha: Some(2.0), seed: Some(u64::MAX), ..Metadata::default() },
            },
        ]
    }

    #[test]
    fn frames_round_trip_exactly() {
        let text = to_string(&frames());
        let second = text.lines().nth(1).unwrap();
        let xy = number((-0.3f64 - (-0.3f64).round()) * 4.5);
        assert!(
            second.starts_with(&format!("Lattice=\"4.5 0.0 0.0 {xy} 4.5 0.0 0.0 0.0 1.0\" Properties={PROPERTIES}"))
        );
        assert!(second.ends_with(" frame=\"post step\""), "{second}");
        assert_eq!(text.lines().nth(3), Some("He 2.0 1.5 0.0 0.7 2"));
        assert_eq!(parse(&text, Path::new("t.xyz")).unwrap(), frames());
    }

    #[test]
    fn foreign_columns_and_errors() {
        let text =
            "2\nProperties=id:I:1:pos:R:2:radius:R:1 lattice=\"3 0 0 0.5 3 0 0 0 2\"\n7 0.5 0.5 0.25\n8 2.9 1.0 0.5\n";
        let f = &parse(text, Path::new("f.xyz")).unwrap()[0];
        assert_eq!(f.configuration.cell, LeesEdwardsBox::new(3.0, 0.5 / 3.0));
        assert_eq!(f.configuration.diameters, vec![0.5, 1.0]);
        let bad =
            |from: &str, to: &str| parse(&text.replacen(from, to, 1), Path::new("f.xyz")).unwrap_err().to_string();
        assert_eq!(bad("0.25", "-0.25"), "extended XYZ file f.xyz: line 3: radius = -0.25 must be > 0");
        assert_eq!(bad("2.9", "2.9x"), "extended XYZ file f.xyz: line 4: x = \"2.9x\" is not a finite number");
        assert_eq!(
            bad(":radius:R:1", ""),
            "extended XYZ file f.xyz: line 2: Properties has no radius column (the diameters are 2 × radius)"
        );
        assert_eq!(
            bad("8 2.9 1.0 0.5\n", ""),
            "extended XYZ file f.xyz: the frame at line 1 has 1 atom rows (its count says 2)"
        );
        assert!(bad("3 0 0 0.5 3", "3 0 0 0.5 3.5")
            .contains("line 2: Lattice = \"3 0 0 0.5 3.5 0 0 0 2\" is not a sheared square box"));
        assert!(bad(" lattice=\"3 0 0 0.5 3 0 0 0 2\"", "").ends_with("line 2: Lattice is missing (the box)"));
        assert_eq!(
            bad("2\n", "two\n"),
            "extended XYZ file f.xyz: line 1: atom count = \"two\" is not an integer in range"
        );
    }
}
