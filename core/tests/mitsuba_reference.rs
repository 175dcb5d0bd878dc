//! kestrel against committed Mitsuba 3 references, by a noise-aware z-test.
//! References: data/references/README.md says how each was made.

mod common;
use common::*;

#[test]
fn shared_cornell_box_matches_mitsuba() {
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/cornell-box/scene.xml");
    let params = [("integrator", "path"), ("resx", "128"), ("resy", "128")];
    let (mean, var) = render_runs(&scene, &params, None, 64, 8);
    let cmp = against_reference(&mean, &var, 8, &workspace().join("data/references/cornell-box_128.exr"));
    println!("{cmp}");
    assert!(cmp.passed(), "{cmp}");
}
