//! Result files: the HDF5 output of one protocol run (a CLI command or an engine job).
//!
//! Layout (format_version 1): root attributes `format_version` = 1, `kind` (the protocol
//! name), and any number of scalar f64 or string attributes (parameters, fitted exponents);
//! 1D float64 datasets under `/series/` (curves on their grids, e.g. `time`, `g_t`); and
//! configurations under `/configurations/<name>/` (datasets `positions` `[N, 2]` and `diameters`
//! `[N]`, attributes `box_length`, `shear_strain`). Written atomically.

use super::atomic::replace_atomically;
use super::packing::ParameterValue;
use crate::kernel::{Configuration, LeesEdwardsBox};
use hdf5::types::VarLenUnicode;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Version of the result-file layout.
pub const RESULT_FORMAT_VERSION: i64 = 1;

/// A failure reading or writing a result file.
#[derive(Debug, Error)]
#[error("result file {path}: {message}")]
pub struct ResultFileError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong (one line).
    pub message: String,
}

/// The contents of a result file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResultFile {
    /// Protocol name (`"aqs"`, `"step"`, …).
    pub kind: String,
    /// Scalar attributes.
    pub attributes: BTreeMap<String, ParameterValue>,
    /// Curves (1D float64).
    pub series: BTreeMap<String, Vec<f64>>,
    /// Named configurations.
    pub configurations: BTreeMap<String, Configuration>,
}

impl ResultFile {
    /// An empty result of `kind`.
    pub fn new(kind: &str) -> Self {
        Self { kind: kind.to_string(), ..Self::default() }
    }

    /// Adds a numeric attribute.
    pub fn number(&mut self, key: &str, v: f64) -> &mut Self {
        self.attributes.insert(key.to_string(), ParameterValue::Number(v));
        self
    }

    /// Adds a text attribute.
    pub fn text(&mut self, key: &str, v: &str) -> &mut Self {
        self.attributes.insert(key.to_string(), ParameterValue::Text(v.to_string()));
        self
    }

    /// Adds a curve.
    pub fn curve(&mut self, key: &str, v: Vec<f64>) -> &mut Self {
        self.series.insert(key.to_string(), v);
        self
    }

    /// Adds a configuration.
    pub fn configuration(&mut self, key: &str, c: &Configuration) -> &mut Self {
        self.configurations.insert(key.to_string(), c.clone());
        self
    }
}

fn attr<T: hdf5::H5Type>(loc: &hdf5::Location, name: &str, v: &T) -> hdf5::Result<()> {
    loc.new_attr::<T>().shape(()).create(name)?.write_scalar(v)
}

fn write_contents(tmp: &Path, r: &ResultFile) -> hdf5::Result<()> {
    let file = hdf5::File::create(tmp)?;
    attr(&file, "format_version", &RESULT_FORMAT_VERSION)?;
    let kind: VarLenUnicode = r.kind.parse().map_err(|e| hdf5::Error::from(format!("kind: {e}")))?;
    attr(&file, "kind", &kind)?;
    for (k, v) in &r.attributes {
        match v {
            ParameterValue::Number(x) => attr(&file, k, x)?,
            ParameterValue::Text(s) => {
                let s: VarLenUnicode =
                    s.parse().map_err(|e| hdf5::Error::from(format!("attribute {k}: {e}")))?;
                attr(&file, k, &s)?
            }
        }
    }
    let series = file.create_group("series")?;
    for (k, v) in &r.series {
        series.new_dataset_builder().with_data(v.as_slice()).create(k.as_str())?;
    }
    let configurations = file.create_group("configurations")?;
    for (k, c) in &r.configurations {
        let g = configurations.create_group(k)?;
        let flat: Vec<f64> = c.positions.iter().flat_map(|p| [p[0], p[1]]).collect();
        g.new_dataset::<f64>().shape([c.len(), 2]).create("positions")?.write_raw(&flat)?;
        g.new_dataset_builder().with_data(c.diameters.as_slice()).create("diameters")?;
        attr(&g, "box_length", &c.cell.length())?;
        attr(&g, "shear_strain", &c.cell.strain())?;
    }
    file.flush()?;
    file.close()
}

/// Writes `r` to `path` atomically.
pub fn write_results(path: &Path, r: &ResultFile) -> Result<(), ResultFileError> {
    replace_atomically(path, |tmp| write_contents(tmp, r))
        .map_err(|message| ResultFileError { path: path.to_path_buf(), message })
}

/// Reads a result file written by [`write_results`].
pub fn read_results(path: &Path) -> Result<ResultFile, ResultFileError> {
    let err = |e: hdf5::Error| ResultFileError { path: path.to_path_buf(), message: e.to_string() };
    if !path.exists() {
        return Err(ResultFileError { path: path.to_path_buf(), message: "no such file".into() });
    }
    let file = hdf5::File::open(path).map_err(err)?;
    let kind: VarLenUnicode = file.attr("kind").and_then(|a| a.read_scalar()).map_err(err)?;
    let mut out = ResultFile::new(kind.as_str());
    for name in file.attr_names().map_err(err)? {
        if name == "kind" || name == "format_version" {
            continue;
        }
        let a = file.attr(&name).map_err(err)?;
        if let Ok(x) = a.read_scalar::<f64>() {
            out.number(&name, x);
        } else if let Ok(s) = a.read_scalar::<VarLenUnicode>() {
            out.text(&name, s.as_str());
        }
    }
    let series = file.group("series").map_err(err)?;
    for name in series.member_names().map_err(err)? {
        let v = series.dataset(&name).and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        out.series.insert(name, v);
    }
    let configurations = file.group("configurations").map_err(err)?;
    for name in configurations.member_names().map_err(err)? {
        let g = configurations.group(&name).map_err(err)?;
        let flat = g.dataset("positions").and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        let diameters = g.dataset("diameters").and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        let l: f64 = g.attr("box_length").and_then(|a| a.read_scalar()).map_err(err)?;
        let gamma: f64 = g.attr("shear_strain").and_then(|a| a.read_scalar()).map_err(err)?;
        let positions = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        out.configurations
            .insert(name, Configuration::new(positions, diameters, LeesEdwardsBox::new(l, gamma)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.h5");
        let c = crate::random::random_configuration(10, &Default::default(), 0.8, 3);
        let mut r = ResultFile::new("step");
        r.number("gamma", 1e-6).text("note", "ok").curve("time", vec![0.0, 0.1, 1.0 / 3.0]);
        r.configuration("relaxed", &c);
        write_results(&p, &r).unwrap();
        assert_eq!(read_results(&p).unwrap(), r);
        assert!(read_results(&dir.path().join("none.h5")).is_err());
    }
}
