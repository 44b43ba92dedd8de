//! LAMMPS data files (`read_data`, `atom_style sphere`) of one 2D configuration.
//!
//! Written:
//! ```text
//! jamrheo configuration shear_strain=0.0123 alpha=2.0 epsilon=1.0 phi_j=0.84 seed=7
//!
//! 32 atoms
//! 2 atom types
//!
//! 0.0 6.1 xlo xhi
//! 0.0 6.1 ylo yhi
//! -0.5 0.5 zlo zhi
//! 0.075 0.0 0.0 xy xz yz
//!
//! Atoms # sphere
//!
//! 1 1 1.0 1.0 0.52 3.1 0.0
//! …
//! ```
//! Columns of `Atoms`: `id type diameter density x y z` (optionally image flags `nx ny nz`,
//! read and ignored). Types are the size classes, the distinct diameters ascending (type 1 the
//! smallest); density is written 1 (LAMMPS's mass per volume, unused by jamrheo). The box is
//! `[0, L)² × [−½, ½)` (`z = 0`, a thin slab as 2D LAMMPS wants it).
//!
//! Lees-Edwards offset ↔ tilt: LAMMPS's triclinic cell has edge vectors `a = (L, 0, 0)` and
//! `b = (xy, L, 0)`, so the periodic image above the box is shifted by `xy` in x, as
//! jamrheo's is by `γL` (positive `γ`: the top moves in +x). jamrheo writes
//! `xy = (γ − round γ) L ∈ [−L/2, L/2]`, the range LAMMPS accepts without `box tilt large`,
//! and keeps `γ` itself (which the tilt alone does not) as `shear_strain=` on the title line.
//! Read back: `γ` = the title's `shear_strain` when it agrees with `xy` modulo L, else an
//! error; `xy / L` when the title has none. Positions are written wrapped into the square
//! `[0, L)²`; LAMMPS remaps them into its tilted cell on read (the same points, shifted by
//! lattice vectors), and a file whose atoms lie in the tilted cell is wrapped back into the
//! square with the Lees-Edwards rule. `xlo`, `ylo` are subtracted on read; the box must be
//! square (`xhi − xlo = yhi − ylo`), `xz = yz = 0` and every `z = 0`.
//!
//! The title line's other `key=value` words (`alpha`, `epsilon`, `phi_j`, `dphi`, `seed`)
//! are the [`Metadata`]; LAMMPS ignores them.

use std::collections::BTreeMap;
use std::path::Path;

use super::text::{key_values, metadata_of, number, size_classes, strain_of_tilt, Ctx, Frame, TextFileError};
use super::text::{Metadata, SHEAR_STRAIN};
use crate::kernel::{Configuration, LeesEdwardsBox};

const FORMAT: &str = "LAMMPS data";

/// The text of a LAMMPS data file holding `frame` (format above).
pub fn to_string(frame: &Frame) -> String {
    let cfg = &frame.configuration;
    let l = cfg.cell.length();
    let mut title = format!("jamrheo configuration {SHEAR_STRAIN}={}", number(cfg.cell.strain()));
    for (key, value) in frame.metadata.words() {
        title.push_str(&format!(" {key}={value}"));
    }
    let (classes, class) = size_classes(&cfg.diameters);
    let mut s = String::with_capacity(80 * (cfg.len() + 16));
    s.push_str(&title);
    s.push_str("\n\n");
    s.push_str(&format!("{} atoms\n{} atom types\n\n", cfg.len(), classes.len().max(1)));
    s.push_str(&format!("0.0 {} xlo xhi\n0.0 {} ylo yhi\n-0.5 0.5 zlo zhi\n", number(l), number(l)));
    s.push_str(&format!("{} 0.0 0.0 xy xz yz\n\nAtoms # sphere\n\n", number(cfg.cell.image_offset())));
    for (j, (p, d)) in cfg.positions.iter().zip(&cfg.diameters).enumerate() {
        s.push_str(&format!("{} {} {} 1.0 {} {} 0.0\n", j + 1, class[j], number(*d), number(p[0]), number(p[1])));
    }
    s
}

/// Writes `frame` as a LAMMPS data file, replacing `path` atomically.
///
/// # Errors
/// A [`TextFileError`] when the file cannot be written (its previous contents are then kept).
pub fn write_lammps(path: &Path, frame: &Frame) -> Result<(), TextFileError> {
    Ctx { format: FORMAT, path }.write(&to_string(frame))
}

/// Reads a LAMMPS data file (format above).
///
/// # Errors
/// A [`TextFileError`] naming the line and the field for every input it cannot take.
pub fn read_lammps(path: &Path) -> Result<Frame, TextFileError> {
    let ctx = Ctx { format: FORMAT, path };
    parse_with(ctx, &ctx.read()?)
}

/// Parses the text of a LAMMPS data file, as if read from `path`.
///
/// # Errors
/// As [`read_lammps`].
pub fn parse(text: &str, path: &Path) -> Result<Frame, TextFileError> {
    parse_with(Ctx { format: FORMAT, path }, text)
}

/// One atom of the `Atoms` section.
struct Atom {
    diameter: f64,
    x: f64,
    y: f64,
}

fn parse_with(ctx: Ctx, text: &str) -> Result<Frame, TextFileError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let Some((_, title)) = lines.next() else { return Err(ctx.at(0, "the file is empty")) };
    let (metadata, stated_strain, _) =
        metadata_of(&key_values(title).map_err(|e| ctx.at(1, e))?).map_err(|e| ctx.at(1, e))?;

    let mut atoms_count: Option<usize> = None;
    let mut types: Option<usize> = None;
    let mut x_range: Option<(f64, f64)> = None;
    let mut y_range: Option<(f64, f64)> = None;
    let mut z_range: Option<(f64, f64)> = None;
    let mut tilt = (0.0, 0.0, 0.0);
    let mut atoms: BTreeMap<u64, Atom> = BTreeMap::new();
    let mut atoms_seen = false;

    // header: counts and box, up to the first section
    let mut section: Option<(usize, String)> = None;
    for (n, raw) in lines.by_ref() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let keyword = words.iter().skip_while(|w| w.parse::<f64>().is_ok()).copied().collect::<Vec<_>>().join(" ");
        let numbers = &words[..words.len() - keyword.split_whitespace().count()];
        match (keyword.as_str(), numbers) {
            ("atoms", [k]) => atoms_count = Some(ctx.integer(n, "atoms", k)?),
            ("atom types", [k]) => types = Some(ctx.integer(n, "atom types", k)?),
            ("xlo xhi", [a, b]) => x_range = Some((ctx.real(n, "xlo", a)?, ctx.real(n, "xhi", b)?)),
            ("ylo yhi", [a, b]) => y_range = Some((ctx.real(n, "ylo", a)?, ctx.real(n, "yhi", b)?)),
            ("zlo zhi", [a, b]) => z_range = Some((ctx.real(n, "zlo", a)?, ctx.real(n, "zhi", b)?)),
            ("xy xz yz", [a, b, c]) => tilt = (ctx.real(n, "xy", a)?, ctx.real(n, "xz", b)?, ctx.real(n, "yz", c)?),
            (
                "bonds" | "angles" | "dihedrals" | "impropers" | "bond types" | "angle types" | "dihedral types"
                | "improper types" | "ellipsoids" | "lines" | "triangles" | "bodies",
                [k],
            ) => {
                if ctx.integer::<u64>(n, &keyword, k)? != 0 {
                    return Err(ctx.at(n, format!("{keyword} = {k}: only atoms are supported (atom_style sphere)")));
                }
            }
            (_, []) => {
                section = Some((n, raw.to_string()));
                break;
            }
            _ => return Err(ctx.at(n, format!("header line {line:?} is not one of the supported keywords"))),
        }
    }
    let n_atoms = atoms_count.ok_or_else(|| ctx.at(0, "the header has no 'atoms' line"))?;
    if n_atoms == 0 {
        return Err(ctx.at(0, "atoms = 0: a configuration needs at least one atom"));
    }
    let (xlo, xhi) = x_range.ok_or_else(|| ctx.at(0, "the header has no 'xlo xhi' line"))?;
    let (ylo, yhi) = y_range.ok_or_else(|| ctx.at(0, "the header has no 'ylo yhi' line"))?;

    // sections: Atoms (required), Masses and Velocities (skipped)
    let mut next_section = section;
    while let Some((n, header)) = next_section.take() {
        let (name, style) = match header.split_once('#') {
            Some((name, style)) => (name.trim().to_string(), style.trim().to_string()),
            None => (header.trim().to_string(), String::new()),
        };
        let rows = match name.as_str() {
            "Atoms" => {
                if !style.is_empty() && style != "sphere" {
                    return Err(ctx.at(n, format!("Atoms # {style}: only atom_style sphere is supported")));
                }
                atoms_seen = true;
                n_atoms
            }
            "Masses" => types.unwrap_or(0),
            "Velocities" => n_atoms,
            _ => return Err(ctx.at(n, format!("section {name:?} is not supported (Atoms, Masses, Velocities)"))),
        };
        let mut read = 0;
        for (m, raw) in lines.by_ref() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            if read == rows {
                next_section = Some((m, raw.to_string()));
                break;
            }
            read += 1;
            if name == "Atoms" {
                let (id, atom) = atom_row(ctx, m, line, z_range)?;
                if atoms.insert(id, atom).is_some() {
                    return Err(ctx.at(m, format!("atom id {id} appears twice")));
                }
            }
        }
        if read < rows {
            return Err(ctx.at(0, format!("section {name} has {read} rows (the header says {rows})")));
        }
    }
    if !atoms_seen {
        return Err(ctx.at(0, "the file has no Atoms section"));
    }

    let length = xhi - xlo;
    if !(length > 0.0 && length.is_finite()) {
        return Err(ctx.at(0, format!("xhi - xlo = {} must be > 0", number(length))));
    }
    if ((yhi - ylo) - length).abs() > 1e-12 * length {
        return Err(ctx.at(
            0,
            format!("the box is not square: xhi - xlo = {} but yhi - ylo = {}", number(length), number(yhi - ylo)),
        ));
    }
    let (xy, xz, yz) = tilt;
    if xz != 0.0 || yz != 0.0 {
        return Err(ctx.at(0, format!("xz = {}, yz = {}: a 2D box has xz = yz = 0", number(xz), number(yz))));
    }
    let strain = strain_of_tilt(xy, length, stated_strain).map_err(|e| ctx.at(1, e))?;
    let positions = atoms.values().map(|a| [a.x - xlo, a.y - ylo]).collect();
    let diameters = atoms.values().map(|a| a.diameter).collect();
    let configuration = Configuration::new(positions, diameters, LeesEdwardsBox::new(length, strain));
    Ok(Frame { configuration, name: None, metadata: Metadata { ..metadata } })
}

/// One row of the `Atoms` section: `id type diameter density x y z [nx ny nz]`.
fn atom_row(ctx: Ctx, n: usize, line: &str, z_range: Option<(f64, f64)>) -> Result<(u64, Atom), TextFileError> {
    let w: Vec<&str> = line.split_whitespace().collect();
    if w.len() != 7 && w.len() != 10 {
        return Err(ctx.at(
            n,
            format!("Atoms row has {} fields (atom_style sphere: id type diameter density x y z [nx ny nz])", w.len()),
        ));
    }
    let id: u64 = ctx.integer(n, "id", w[0])?;
    let _type: u64 = ctx.integer(n, "type", w[1])?;
    let diameter = ctx.real(n, "diameter", w[2])?;
    if diameter <= 0.0 {
        return Err(ctx.at(n, format!("diameter = {} must be > 0", w[2])));
    }
    ctx.real(n, "density", w[3])?;
    let x = ctx.real(n, "x", w[4])?;
    let y = ctx.real(n, "y", w[5])?;
    let z = ctx.real(n, "z", w[6])?;
    if z != 0.0 {
        let range = z_range.map(|(a, b)| format!(" (zlo zhi = {} {})", number(a), number(b))).unwrap_or_default();
        return Err(ctx.at(n, format!("z = {}: a 2D configuration has z = 0{range}", w[6])));
    }
    for (field, word) in ["nx", "ny", "nz"].iter().zip(w.iter().skip(7)) {
        ctx.integer::<i64>(n, field, word)?;
    }
    Ok((id, Atom { diameter, x, y }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        let cfg = Configuration::new(
            vec![[0.5, 0.25], [2.0, 1.5], [3.5, 4.0]],
            vec![1.0, 1.4, 1.0],
            LeesEdwardsBox::new(4.5, 2.1),
        );
        Frame { configuration: cfg, name: None, metadata: Metadata { alpha: Some(2.5), ..Metadata::default() } }
    }

    #[test]
    fn the_tilt_is_the_remapped_offset_and_the_strain_survives() {
        let text = to_string(&frame());
        assert!(text.starts_with("jamrheo configuration shear_strain=2.1 alpha=2.5\n"), "{text}");
        let offset = (2.1f64 - 2.0) * 4.5;
        assert!(text.contains(&format!("\n{} 0.0 0.0 xy xz yz\n", number(offset))), "{text}");
        assert!(text.contains("\n2 atom types\n"), "{text}");
        assert!(text.contains("\n2 2 1.4 1.0 2.0 1.5 0.0\n"), "{text}");
        let back = parse(&text, Path::new("t.data")).unwrap();
        assert_eq!(back, frame());
    }

    #[test]
    fn a_foreign_file_in_the_tilted_cell_is_wrapped_into_the_square() {
        // LAMMPS's write_data: atoms in the tilted cell, xlo ≠ 0, image flags, no title words
        let text = "LAMMPS data file via write_data\n\n2 atoms\n1 atom types\n\n1.0 5.5 xlo xhi\n-1.0 3.5 ylo yhi\n\
                    -0.5 0.5 zlo zhi\n0.9 0 0 xy xz yz\n\nMasses\n\n1 0.785\n\nAtoms # sphere\n\n\
                    2 1 1.0 1.0 6.3 3.0 0.0 0 0 0\n1 1 1.0 1.0 1.5 -0.5 0.0 1 0 0\n\nVelocities\n\n1 0 0 0\n2 0 0 0\n";
        let f = parse(text, Path::new("w.data")).unwrap();
        assert_eq!(f.configuration.cell, LeesEdwardsBox::new(4.5, 0.2));
        assert_eq!(f.configuration.positions[0], [0.5, 0.5], "id order, shifted by xlo, ylo");
        assert!((f.configuration.positions[1][0] - 0.8).abs() < 1e-12, "{:?}", f.configuration.positions[1]);
        assert_eq!(f.configuration.positions[1][1], 4.0);
        assert_eq!(f.metadata, Metadata::default());
    }

    #[test]
    fn errors_name_the_line_and_the_field() {
        let good = to_string(&frame());
        let bad = |from: &str, to: &str| {
            assert!(good.contains(from), "{from}");
            parse(&good.replacen(from, to, 1), Path::new("b.data")).unwrap_err().to_string()
        };
        assert_eq!(
            bad("2 2 1.4 1.0 2.0", "2 2 1.4 1.0 2.x"),
            "LAMMPS data file b.data: line 14: x = \"2.x\" is not a finite number"
        );
        assert_eq!(bad("2 2 1.4", "2 2 -1.4"), "LAMMPS data file b.data: line 14: diameter = -1.4 must be > 0");
        assert_eq!(
            bad("1.5 0.0\n", "1.5 0.2\n"),
            "LAMMPS data file b.data: line 14: z = 0.2: a 2D configuration has z = 0 (zlo zhi = -0.5 0.5)"
        );
        assert_eq!(bad("3 1 1.0", "2 1 1.0"), "LAMMPS data file b.data: line 15: atom id 2 appears twice");
        assert_eq!(
            bad("Atoms # sphere", "Atoms # atomic"),
            "LAMMPS data file b.data: line 11: Atoms # atomic: only atom_style sphere is supported"
        );
        assert_eq!(bad("3 atoms", "4 atoms"), "LAMMPS data file b.data: section Atoms has 3 rows (the header says 4)");
        assert!(
            bad("0.0 4.5 ylo", "0.0 4.6 ylo").contains(": the box is not square: xhi - xlo = 4.5 but yhi - ylo = 4.6")
        );
        assert!(bad("shear_strain=2.1", "shear_strain=2.3")
            .starts_with("LAMMPS data file b.data: line 1: shear_strain = 2.3"));
        assert!(bad("3.5 4.0 0.0", "3.5 4.0").contains("line 15: Atoms row has 6 fields"));
        for e in [bad("3 atoms", "3 atomz"), bad("alpha=2.5", "alpha=two")] {
            assert_eq!(e.lines().count(), 1, "{e}");
        }
    }
}
