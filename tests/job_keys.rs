//! The job keys of the shipped campaigns, and where each job sits in its grid, are those of
//! the builds that submitted them: a digest per campaign file of its expanded jobs (key, kind,
//! seed and grid coordinates), taken with the build before the grid point became one type.
//! A change here means `jamrheo plan` would report new jobs against a database submitted by
//! an earlier build.

use jamrheo::engine::{campaign, graph};
use sha2::{Digest, Sha256};
use std::path::Path;

/// (campaign file, jobs, SHA-256 of its sorted job lines). The three campaigns whose
/// oscillatory shear runs on RKC (confirmation, confirmation-1156, paper-oscillatory) were
/// re-keyed once, by dense output: those jobs' parameters now say `"dense_output": true` and
/// the tolerance 1e-3, so they are new work beside the landing runs submitted before; no
/// other job of any campaign changed key (oscillatory jobs are no job's input).
const CAMPAIGNS: [(&str, usize, &str); 9] = [
    ("quickstart.toml", 116, "77b4e1ba3a999635c11e23555e0a983c44d8451a59c56f472e2443dd8030681d"),
    ("validation.toml", 1320, "dad154dae49f17e8ddebfec9cb19857b3496794e39c5dca244206646b9a385e7"),
    ("validation-large.toml", 512, "16df43c012d25e622c650fa45830066685cb7049437183afdbf32f534cede0b9"),
    ("validation-large-1156.toml", 128, "86a616d137fe25dc236ef821032661334a39d16d5be6f337e2bebbac3c6ffb31"),
    ("confirmation.toml", 3008, "332057652a2db2f01f4f18da59b26949502cbd0392d1545caf159c404fcaf604"),
    ("confirmation-1156.toml", 3008, "4a71c3eb59f0d7d9f9c05a4085db812d608a2b84eab6d13b475d9f99ab1d0b42"),
    ("paper-relaxation.toml", 2200, "a75737065f397fdb1ca93c0f935d5c63b2354693f755d71db1abf1987a5eeb23"),
    ("paper-oscillatory.toml", 41550, "553b5ad39c7b8546a12b4cdd9b385fd88ae406668656199d58cccf814cee4f2e"),
    ("paper-modes.toml", 400, "9bf2bfd5622923b96e077babfe33554b996c02feb2726c673109d881688d2666"),
];

fn digest(file: &str) -> (usize, String) {
    let c = campaign::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns").join(file)).unwrap();
    let mut lines: Vec<String> = graph::expand(&c)
        .into_iter()
        .map(|j| {
            format!(
                "{} {} {} {:?} {:?} {:?}",
                j.key,
                j.kind.as_str(),
                j.seed,
                j.point.dphi,
                j.point.gamma,
                j.point.omega
            )
        })
        .collect();
    lines.sort_unstable();
    let h = Sha256::digest(lines.join("\n").as_bytes());
    (lines.len(), h.iter().map(|b| format!("{b:02x}")).collect())
}

#[test]
fn shipped_campaigns_expand_to_the_jobs_earlier_builds_submitted() {
    // every campaign at once, so that a change shows all the campaigns it touches
    let expected: Vec<(&str, usize, String)> = CAMPAIGNS.iter().map(|&(f, n, d)| (f, n, d.to_string())).collect();
    let found: Vec<(&str, usize, String)> = CAMPAIGNS
        .iter()
        .map(|&(f, _, _)| {
            let (n, d) = digest(f);
            (f, n, d)
        })
        .collect();
    assert_eq!(found, expected, "jobs' keys or grid points changed");
}

#[test]
fn every_shipped_campaign_is_checked() {
    let mut files: Vec<String> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|f| f.ends_with(".toml"))
        .collect();
    files.sort();
    let mut listed: Vec<String> = CAMPAIGNS.iter().map(|c| c.0.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}
