//! Importer round trip: NASA's MAT file reproduces the shipped CSV tables to 1e-9, and the
//! imported directory loads as a database.

mod common;

use spinx::model::coeffs::BODY as COEFFS;
use spinx::model::database::Database;
use spinx::model::import;

#[test]
fn importing_the_mat_file_reproduces_the_csv_tables() {
    let Some(_) = common::gtm() else { return };
    let shared = common::gtm_dir();
    let out = tempfile::tempdir().unwrap();
    let written = import::import(&shared.join("T2_polynomial_aerodatabase.mat"), out.path())
        .expect("import succeeds");
    assert!(written.len() >= 11, "{written:?}");
    let mut compared = 0;
    for entry in std::fs::read_dir(shared.join("tables")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        let want = read_rows(&path);
        let got = read_rows(&out.path().join("tables").join(&name));
        assert_eq!(want.0, got.0, "{name}: header");
        assert_eq!(want.1.len(), got.1.len(), "{name}: row count");
        for (i, (a, b)) in want.1.iter().zip(&got.1).enumerate() {
            for (j, (x, y)) in a.iter().zip(b).enumerate() {
                let tol = 1e-9 * x.abs().max(1.0);
                assert!(
                    (x - y).abs() <= tol,
                    "{name} row {} col {}: {x} vs {y}",
                    i + 2,
                    want.0[j]
                );
            }
        }
        compared += 1;
    }
    assert_eq!(compared, 10, "all ten shipped tables compared");
    // The imported directory is a database in its own right (with its own manifest).
    let db = Database::load(out.path()).expect("imported database loads");
    assert_eq!(db.static_.table.outputs, COEFFS.map(String::from).to_vec());
}

fn read_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|c| c.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_missing_or_bad_mat_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = import::import(&dir.path().join("nope.mat"), dir.path()).unwrap_err();
    assert!(err.to_string().contains("nope.mat"), "{err}");
    let bad = dir.path().join("bad.mat");
    std::fs::write(&bad, b"MATLAB 5.0 MAT-file, but not really").unwrap();
    let err = import::import(&bad, dir.path()).unwrap_err();
    assert!(err.to_string().contains("bad.mat"), "{err}");
    // A truncated compressed file (the parser itself would panic on it).
    let Some(_) = common::gtm() else { return };
    let full = std::fs::read(common::gtm_dir().join("T2_polynomial_aerodatabase.mat")).unwrap();
    let cut = dir.path().join("cut.mat");
    std::fs::write(&cut, &full[..3000]).unwrap();
    let err = import::import(&cut, &dir.path().join("out")).unwrap_err();
    assert!(
        err.to_string().contains("cut.mat") && err.to_string().contains("MAT"),
        "{err}"
    );
    assert!(
        !dir.path().join("out/tables/static.csv").exists(),
        "no partial output"
    );
}
