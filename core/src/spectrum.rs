//! `<spectrum>` values in RGB mode, as Mitsuba's scalar_rgb converts them: a wavelength
//! list is integrated against the CIE 1931 colour matching functions (5 nm table,
//! linear interpolation) and turned into linear sRGB. Reflectance-like spectra are
//! weighted by D65 and clamped to [0, 1]; emission spectra are neither.
//!
//! The forms, as in Mitsuba 3:
//! ```xml
//! <spectrum name="reflectance" value="0.5"/>                       <!-- uniform -->
//! <spectrum name="reflectance" value="400:0.1, 500:0.5, 700:0.3"/> <!-- wavelength:value -->
//! <spectrum name="eta" filename="gold.spd"/>        <!-- lines "wavelength value", # comments -->
//! <spectrum name="radiance" type="uniform"><float name="value" value="2"/></spectrum>
//! <spectrum name="radiance" type="d65"><float name="scale" value="3"/></spectrum>
//! <spectrum name="radiance" type="blackbody"><float name="temperature" value="3200"/></spectrum>
//! <spectrum name="radiance" type="regular">
//!     <float name="wavelength_min" value="400"/><float name="wavelength_max" value="700"/>
//!     <string name="values" value="0.1, 0.5, 0.9, 0.3"/>
//! </spectrum>
//! <spectrum name="radiance" type="irregular">
//!     <string name="wavelengths" value="400, 500, 700"/><string name="values" value="0.1, 0.5, 0.3"/>
//! </spectrum>
//! ```
//! Mitsuba's RGB variants turn `d65` into white times `scale` and refuse `blackbody`,
//! `regular` and `irregular`, which only its spectral variants render; kestrel converts
//! those as its spectral film would see them: a blackbody is Planck's law in W m^-2
//! sr^-1 nm^-1 over 360-830 nm (Mitsuba's units), and regular and irregular spectra are
//! wavelength lists like any other (measured against Mitsuba's `scalar_spectral`, see
//! `core/tests/parser.rs`).

use crate::error::{Error, Loc, Result};
use crate::math::Spectrum;

const CIE_MIN: f32 = 360.0;
const CIE_MAX: f32 = 830.0;
const CIE_Y_NORMALIZATION: f64 = 0.009367658735689113;

/// Parse `value="0.5"` (uniform) or `value="400:0.1, 500:0.2, ..."`.
pub fn parse_spectrum(value: &str, loc: &Loc) -> Result<Spectrum> {
    parse_spectrum_in(value, loc, false)
}

pub fn parse_spectrum_in(value: &str, loc: &Loc, emission: bool) -> Result<Spectrum> {
    let v = value.trim();
    if !v.contains(':') {
        let f: f32 = v
            .parse()
            .map_err(|_| Error::at(loc, format!("spectrum '{v}' is not a number or a wavelength:value list")))?;
        if !f.is_finite() {
            return Err(Error::at(loc, "spectrum value is not finite"));
        }
        return Ok(Spectrum::splat(f));
    }
    let mut wl = Vec::new();
    let mut vals = Vec::new();
    for pair in v.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (a, b) = pair
            .split_once(':')
            .ok_or_else(|| Error::at(loc, format!("spectrum entry '{pair}' is not wavelength:value")))?;
        let w: f32 =
            a.trim().parse().map_err(|_| Error::at(loc, format!("spectrum wavelength '{a}' is not a number")))?;
        let x: f32 = b.trim().parse().map_err(|_| Error::at(loc, format!("spectrum value '{b}' is not a number")))?;
        if !w.is_finite() || !x.is_finite() {
            return Err(Error::at(loc, format!("spectrum entry '{pair}' is not finite")));
        }
        if let Some(&last) = wl.last() {
            if w <= last {
                return Err(Error::at(loc, "spectrum wavelengths must increase"));
            }
        }
        wl.push(w);
        vals.push(x);
    }
    if wl.len() < 2 {
        return Err(Error::at(loc, "a spectrum list needs at least two wavelengths"));
    }
    Ok(spectrum_list_to_srgb(&wl, &vals, !emission, !emission))
}

/// Mitsuba's spectrum file: one "wavelength value" pair per line, blank lines and
/// lines starting with `#` skipped; returned as a `wavelength:value, ...` list.
pub fn parse_spd(bytes: &[u8], path: &std::path::Path) -> Result<String> {
    let text = std::str::from_utf8(bytes).map_err(|_| Error::file(path, "not valid UTF-8"))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_whitespace();
        let (Some(w), Some(v), None) = (it.next(), it.next(), it.next()) else {
            return Err(Error::file(path, format!("line {}: expected 'wavelength value', found '{line}'", i + 1)));
        };
        for x in [w, v] {
            if !x.parse::<f32>().is_ok_and(f32::is_finite) {
                return Err(Error::file(path, format!("line {}: '{x}' is not a finite number", i + 1)));
            }
        }
        out.push(format!("{w}:{v}"));
    }
    if out.len() < 2 {
        return Err(Error::file(path, "a spectrum file needs at least two wavelength value lines"));
    }
    Ok(out.join(", "))
}

/// `<spectrum type="...">`: the plugin forms (see the module header).
pub fn spectrum_plugin(n: &crate::xml::Node, emission: bool) -> Result<Spectrum> {
    let ty = n.req_attr("type")?;
    let mut floats: Vec<(&str, f32, &Loc)> = Vec::new();
    let mut strings: Vec<(&str, &str, &Loc)> = Vec::new();
    for c in &n.children {
        let name = c.req_attr("name")?;
        match c.tag.as_str() {
            "float" | "integer" => {
                let v = crate::xml::props::parse_floats(c.req_attr("value")?, &c.loc, name)?;
                let [v] = v.as_slice() else { return Err(Error::at(&c.loc, format!("'{name}' needs one number"))) };
                if !v.is_finite() {
                    return Err(Error::at(&c.loc, format!("'{name}' must be finite")));
                }
                floats.push((name, *v as f32, &c.loc));
            }
            "string" => strings.push((name, c.req_attr("value")?, &c.loc)),
            other => {
                return Err(Error::at(
                    &c.loc,
                    format!("<{other} name=\"{name}\"> is not a parameter of a {ty} spectrum"),
                ))
            }
        }
    }
    let allowed: &[&str] = match ty {
        "uniform" => &["value"],
        "d65" => &["scale"],
        "blackbody" => &["temperature"],
        "regular" => &["wavelength_min", "wavelength_max", "values"],
        "irregular" => &["wavelengths", "values"],
        other => {
            return Err(Error::at(
                &n.loc,
                format!("unknown spectrum type '{other}' (kestrel has: uniform, d65, blackbody, regular, irregular)"),
            ))
        }
    };
    let names = floats.iter().map(|f| (f.0, f.2)).chain(strings.iter().map(|s| (s.0, s.2)));
    for (name, loc) in names {
        if !allowed.contains(&name) {
            return Err(Error::at(
                loc,
                format!("'{name}' is not a parameter of a {ty} spectrum (it takes {})", allowed.join(", ")),
            ));
        }
    }
    let float = |k: &str| floats.iter().find(|f| f.0 == k).map(|f| f.1);
    let need_float =
        |k: &str| float(k).ok_or_else(|| Error::at(&n.loc, format!("a {ty} spectrum needs <float name=\"{k}\">")));
    let list = |k: &str| -> Result<Vec<f32>> {
        let (_, v, loc) = strings
            .iter()
            .find(|s| s.0 == k)
            .ok_or_else(|| Error::at(&n.loc, format!("a {ty} spectrum needs <string name=\"{k}\">")))?;
        let v = crate::xml::props::parse_floats(v, loc, k)?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::at(loc, format!("'{k}' must be finite")));
        }
        Ok(v.into_iter().map(|x| x as f32).collect())
    };
    let bounded = !emission;
    match ty {
        "uniform" => Ok(Spectrum::splat(float("value").unwrap_or(1.0))),
        "d65" => Ok(Spectrum::splat(float("scale").unwrap_or(1.0))),
        "blackbody" => {
            let t = need_float("temperature")?;
            if !(t > 0.0) {
                return Err(Error::at(&n.loc, "a blackbody's temperature must be positive (kelvin)"));
            }
            Ok(blackbody_to_srgb(t as f64, bounded, bounded))
        }
        "regular" => {
            let (lo, hi, values) = (need_float("wavelength_min")?, need_float("wavelength_max")?, list("values")?);
            if values.len() < 2 || !(hi > lo) {
                return Err(Error::at(
                    &n.loc,
                    "a regular spectrum needs at least two values and wavelength_max > wavelength_min",
                ));
            }
            let step = (hi - lo) / (values.len() - 1) as f32;
            let wl: Vec<f32> = (0..values.len()).map(|i| lo + step * i as f32).collect();
            Ok(spectrum_list_to_srgb(&wl, &values, bounded, bounded))
        }
        _ => {
            let (wl, values) = (list("wavelengths")?, list("values")?);
            if wl.len() != values.len() || wl.len() < 2 || wl.windows(2).any(|w| w[1] <= w[0]) {
                return Err(Error::at(
                    &n.loc,
                    "an irregular spectrum needs as many values as wavelengths, at least two, wavelengths increasing",
                ));
            }
            Ok(spectrum_list_to_srgb(&wl, &values, bounded, bounded))
        }
    }
}

/// Planck's law in Mitsuba's units (W m^-2 sr^-1 nm^-1) at wavelength `nm`.
pub fn planck(nm: f64, kelvin: f64) -> f64 {
    const C: f64 = 2.99792458e8;
    const H: f64 = 6.62607004e-34;
    const K: f64 = 1.38064852e-23;
    let l = nm * 1e-9;
    let v = 1e-9 * 2.0 * H * C * C / (l.powi(5) * ((H * C / (K * l * kelvin)).exp() - 1.0));
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

fn table_lookup<const N: usize>(table: &[[f32; N]; 95], w: f32) -> [f32; N] {
    let t = (w - CIE_MIN) / 5.0;
    let i = (t.floor() as isize).clamp(0, 93) as usize;
    let f = (t - i as f32).clamp(0.0, 1.0);
    let mut out = [0.0; N];
    for c in 0..N {
        out[c] = table[i][c] * (1.0 - f) + table[i + 1][c] * f;
    }
    out
}

pub fn cie1931_xyz(w: f32) -> [f32; 3] {
    if !(CIE_MIN..=CIE_MAX).contains(&w) {
        return [0.0; 3];
    }
    table_lookup(&CIE1931_XYZ_5NM, w)
}

fn d65(w: f32) -> f32 {
    table_lookup(&CIE_D65_5NM_1, w)[0]
}

pub fn xyz_to_srgb(xyz: [f64; 3]) -> Spectrum {
    let [x, y, z] = xyz;
    Spectrum::new(
        (3.240479 * x - 1.537150 * y - 0.498535 * z) as f32,
        (-0.969256 * x + 1.875991 * y + 0.041556 * z) as f32,
        (0.055648 * x - 0.204043 * y + 1.057311 * z) as f32,
    )
}

/// Mitsuba's `spectrum_list_to_srgb`: a 1000-step Riemann sum over the CIE range.
pub fn spectrum_list_to_srgb(wavelengths: &[f32], values: &[f32], bounded: bool, with_d65: bool) -> Spectrum {
    let (lo, hi) = (wavelengths[0], *wavelengths.last().unwrap());
    let value = |x: f32| {
        if x < lo || x > hi {
            return None;
        }
        let k = wavelengths.partition_point(|&w| w <= x).clamp(1, wavelengths.len() - 1) - 1;
        let (w0, w1) = (wavelengths[k], wavelengths[k + 1]);
        let t = ((x - w0) / (w1 - w0)).clamp(0.0, 1.0);
        Some(values[k] * (1.0 - t) + values[k + 1] * t)
    };
    spectrum_fn_to_srgb(value, bounded, with_d65)
}

/// A blackbody's colour, integrated as [`spectrum_list_to_srgb`] integrates lists.
pub fn blackbody_to_srgb(kelvin: f64, bounded: bool, with_d65: bool) -> Spectrum {
    spectrum_fn_to_srgb(|x| Some(planck(x as f64, kelvin) as f32), bounded, with_d65)
}

/// The sRGB of a spectrum given as a function of wavelength (None: zero there).
fn spectrum_fn_to_srgb(value: impl Fn(f32) -> Option<f32>, bounded: bool, with_d65: bool) -> Spectrum {
    let steps = 1000;
    let mut acc = [0.0f64; 3];
    for i in 0..steps {
        let x = CIE_MIN + (i as f32 / (steps - 1) as f32) * (CIE_MAX - CIE_MIN);
        let Some(v) = value(x) else { continue };
        let mut xyz = cie1931_xyz(x);
        if with_d65 {
            let d = d65(x);
            xyz.iter_mut().for_each(|c| *c *= d);
        }
        for c in 0..3 {
            acc[c] += (xyz[c] * v) as f64;
        }
    }
    // The D65 table is scaled to about 1, so both cases normalise by the Y integral.
    let scale = (CIE_MAX - CIE_MIN) as f64 / steps as f64 * CIE_Y_NORMALIZATION;
    let rgb = xyz_to_srgb([acc[0] * scale, acc[1] * scale, acc[2] * scale]);
    if bounded {
        rgb.clamp(Spectrum::ZERO, Spectrum::ONE)
    } else {
        rgb
    }
}

#[allow(clippy::excessive_precision)]
/// CIE 1931 2-degree colour matching functions, 360..=830 nm every 5 nm.
pub const CIE1931_XYZ_5NM: [[f32; 3]; 95] = [
    [0.00012989999959245324, 3.916999958164524e-06, 0.0006061000167392194],
    [0.00023210000654216856, 6.965000011405209e-06, 0.0010860000038519502],
    [0.00041489998693577945, 1.2389999938022811e-05, 0.0019460000330582261],
    [0.0007416000007651746, 2.2019999960321002e-05, 0.0034860000014305115],
    [0.0013680000556632876, 3.899999865097925e-05, 0.006450001150369644],
    [0.0022360000293701887, 6.399999983841553e-05, 0.010549990460276604],
    [0.004242999944835901, 0.00011999999696854502, 0.020050009712576866],
    [0.0076500000432133675, 0.00021699999342672527, 0.03621000051498413],
    [0.014310000464320183, 0.00039599998854100704, 0.0678500086069107],
    [0.023189999163150787, 0.0006399999838322401, 0.11020000278949738],
    [0.04351000115275383, 0.0012100000167265534, 0.20739999413490295],
    [0.07762999832630157, 0.0021800000686198473, 0.37130001187324524],
    [0.13437999784946442, 0.004000000189989805, 0.6456000208854675],
    [0.21477000415325165, 0.007300000172108412, 1.0390501022338867],
    [0.2838999927043915, 0.011599999852478504, 1.385599970817566],
    [0.32850000262260437, 0.016839999705553055, 1.6229599714279175],
    [0.34828001260757446, 0.023000000044703484, 1.747059941291809],
    [0.3480600118637085, 0.02979999966919422, 1.7826000452041626],
    [0.3361999988555908, 0.03799999877810478, 1.7721099853515625],
    [0.31869998574256897, 0.04800000041723251, 1.7440999746322632],
    [0.290800005197525, 0.05999999865889549, 1.6691999435424805],
    [0.25110000371932983, 0.0738999992609024, 1.5281000137329102],
    [0.195360004901886, 0.09098000079393387, 1.2876399755477905],
    [0.1421000063419342, 0.11259999871253967, 1.0419000387191772],
    [0.09564000368118286, 0.13901999592781067, 0.812950074672699],
    [0.057950008660554886, 0.16930000483989716, 0.6161999702453613],
    [0.032010000199079514, 0.20802000164985657, 0.46518000960350037],
    [0.014700000174343586, 0.25859999656677246, 0.353300005197525],
    [0.004900000058114529, 0.3230000138282776, 0.2720000147819519],
    [0.002400000113993883, 0.4072999954223633, 0.21230000257492065],
    [0.00930000003427267, 0.503000020980835, 0.1581999957561493],
    [0.029100000858306885, 0.6082000136375427, 0.11169999837875366],
    [0.06327000260353088, 0.7099999785423279, 0.078249990940094],
    [0.1096000000834465, 0.7932000160217285, 0.0572500117123127],
    [0.1655000001192093, 0.8619999885559082, 0.042160000652074814],
    [0.2257498949766159, 0.914850115776062, 0.029839999973773956],
    [0.2903999984264374, 0.9539999961853027, 0.0203000009059906],
    [0.3596999943256378, 0.9803000092506409, 0.013399999588727951],
    [0.4334498941898346, 0.9949501156806946, 0.008749999105930328],
    [0.5120500922203064, 1.0, 0.005749999079853296],
    [0.5945000052452087, 0.9950000047683716, 0.0038999998942017555],
    [0.6783999800682068, 0.978600025177002, 0.002749999053776264],
    [0.7620999813079834, 0.9520000219345093, 0.002099999925121665],
    [0.8424999713897705, 0.9154000282287598, 0.0017999999690800905],
    [0.9162999987602234, 0.8700000047683716, 0.0016500010387971997],
    [0.978600025177002, 0.8162999749183655, 0.00139999995008111],
    [1.0262999534606934, 0.7570000290870667, 0.0010999999940395355],
    [1.0566999912261963, 0.6948999762535095, 0.0010000000474974513],
    [1.0621999502182007, 0.6309999823570251, 0.0007999999797903001],
    [1.0456000566482544, 0.5667999982833862, 0.0006000000284984708],
    [1.0025999546051025, 0.503000020980835, 0.00033999999868683517],
    [0.9383999705314636, 0.44119998812675476, 0.00023999999393709004],
    [0.8544499278068542, 0.38100001215934753, 0.0001900000061141327],
    [0.7513999938964844, 0.32100000977516174, 9.999999747378752e-05],
    [0.6424000263214111, 0.26499998569488525, 4.9999991460936144e-05],
    [0.5418999791145325, 0.21699999272823334, 2.9999999242136255e-05],
    [0.4478999972343445, 0.17499999701976776, 1.9999999494757503e-05],
    [0.36079999804496765, 0.13819999992847443, 9.999999747378752e-06],
    [0.28349998593330383, 0.10700000077486038, 0.0],
    [0.21870000660419464, 0.08160000294446945, 0.0],
    [0.164900004863739, 0.061000000685453415, 0.0],
    [0.12120000272989273, 0.04458000138401985, 0.0],
    [0.08739999681711197, 0.03200000151991844, 0.0],
    [0.06360000371932983, 0.02319999970495701, 0.0],
    [0.04676999896764755, 0.017000000923871994, 0.0],
    [0.03290000185370445, 0.011920000426471233, 0.0],
    [0.022700000554323196, 0.008209999650716782, 0.0],
    [0.01583999954164028, 0.0057230000384151936, 0.0],
    [0.011359159834682941, 0.004102000035345554, 0.0],
    [0.00811091624200344, 0.00292899995110929, 0.0],
    [0.005790345836430788, 0.0020910000894218683, 0.0],
    [0.0041094571352005005, 0.001484000007621944, 0.0],
    [0.0028993270825594664, 0.0010470000561326742, 0.0],
    [0.002049189992249012, 0.0007399999885819852, 0.0],
    [0.0014399710344150662, 0.0005200000014156103, 0.0],
    [0.0009999492904171348, 0.000361100013833493, 0.0],
    [0.0006900785956531763, 0.00024920000578276813, 0.0],
    [0.0004760212905239314, 0.00017189999925903976, 0.0],
    [0.0003323011042084545, 0.00011999999696854502, 0.0],
    [0.0002348261041333899, 8.479999814881012e-05, 0.0],
    [0.00016615049389656633, 5.999999848427251e-05, 0.0],
    [0.00011741300113499165, 4.239999907440506e-05, 0.0],
    [8.307526877615601e-05, 2.9999999242136255e-05, 0.0],
    [5.870651875738986e-05, 2.119999953720253e-05, 0.0],
    [4.1509938455419615e-05, 1.4989999726822134e-05, 0.0],
    [2.935325937869493e-05, 1.0599999768601265e-05, 0.0],
    [2.0673829567385837e-05, 7.465700036846101e-06, 0.0],
    [1.4559769624611363e-05, 5.257799784885719e-06, 0.0],
    [1.0253979780827649e-05, 3.7028999031463172e-06, 0.0],
    [7.221456144179683e-06, 2.6078000701090787e-06, 0.0],
    [5.085867996967863e-06, 1.8365999494562857e-06, 0.0],
    [3.581651981221512e-06, 1.2934000324094086e-06, 0.0],
    [2.522524937376147e-06, 9.109299980991636e-07, 0.0],
    [1.776508952389122e-06, 6.415299935724761e-07, 0.0],
    [1.2511410432125558e-06, 4.518099956385413e-07, 0.0],
];
#[allow(clippy::excessive_precision)]
/// CIE standard illuminant D65 (scaled by 1/100), 360..=830 nm every 5 nm.
const CIE_D65_5NM_1: [[f32; 1]; 95] = [
    [0.47110626101493835],
    [0.49863624572753906],
    [0.5261662602424622],
    [0.515491247177124],
    [0.5048161745071411],
    [0.5284157991409302],
    [0.5520164370536804],
    [0.693972647190094],
    [0.8359298706054688],
    [0.8800269961357117],
    [0.9241251349449158],
    [0.9339526295661926],
    [0.9437801837921143],
    [0.9096903800964355],
    [0.875601589679718],
    [0.9674353003501892],
    [1.0592700242996216],
    [1.12059485912323],
    [1.1819298267364502],
    [1.185990571975708],
    [1.1900511980056763],
    [1.1751418113708496],
    [1.1602424383163452],
    [1.165606141090393],
    [1.1709699630737305],
    [1.135049819946289],
    [1.0991296768188477],
    [1.1018671989440918],
    [1.1046146154403687],
    [1.0967761278152466],
    [1.088937520980835],
    [1.0737249851226807],
    [1.0585124492645264],
    [1.0731492042541504],
    [1.0877960920333862],
    [1.0712097883224487],
    [1.0546234846115112],
    [1.0528051853179932],
    [1.0509971380233765],
    [1.0305622816085815],
    [1.010127305984497],
    [0.9916127324104309],
    [0.97309809923172],
    [0.9703394174575806],
    [0.9675807952880859],
    [0.9317091703414917],
    [0.8958375453948975],
    [0.9025074243545532],
    [0.909177303314209],
    [0.9071205854415894],
    [0.9050650000572205],
    [0.8954668045043945],
    [0.8858685493469238],
    [0.8635942339897156],
    [0.8413209319114685],
    [0.8433946967124939],
    [0.8454685807228088],
    [0.8269205689430237],
    [0.8083726167678833],
    [0.8093211054801941],
    [0.8102695941925049],
    [0.8206900954246521],
    [0.8311105966567993],
    [0.8109403252601624],
    [0.7907701730728149],
    [0.7475215196609497],
    [0.7042739391326904],
    [0.713808536529541],
    [0.7233431339263916],
    [0.7371808290481567],
    [0.7510195970535278],
    [0.6866492629051208],
    [0.6222788691520691],
    [0.6641061902046204],
    [0.7059335708618164],
    [0.7322039008140564],
    [0.7584742903709412],
    [0.7004202604293823],
    [0.6423673033714294],
    [0.5556246042251587],
    [0.4688829481601715],
    [0.5718513131141663],
    [0.6748195886611938],
    [0.6575333476066589],
    [0.6402470469474792],
    [0.6448996663093567],
    [0.6495522856712341],
    [0.6250455975532532],
    [0.6005399227142334],
    [0.5626955032348633],
    [0.5248520970344543],
    [0.5525376200675964],
    [0.5802232623100281],
    [0.594727635383606],
    [0.6092330813407898],
];

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Spectrum, b: [f32; 3]) -> bool {
        (a - Spectrum::from(b)).abs().max_element() < 2e-4
    }

    /// Expected values printed by Mitsuba 3.9.1's `mi.spectrum_list_to_srgb`.
    #[test]
    fn matches_mitsuba_conversion() {
        let e = spectrum_list_to_srgb(&[400.0, 700.0], &[1.0, 1.0], false, false);
        assert!(close(e, [1.19969, 0.949521, 0.903443]), "{e}");
        let r = spectrum_list_to_srgb(&[400.0, 700.0], &[1.0, 1.0], true, true);
        assert!(close(r, [0.995341, 0.999756, 0.99491]), "{r}");
        let r = spectrum_list_to_srgb(&[400.0, 500.0, 600.0, 700.0], &[0.1, 0.5, 0.9, 0.2], true, true);
        assert!(close(r, [0.833828, 0.68912, 0.265243]), "{r}");
        let e = spectrum_list_to_srgb(&[400.0, 500.0, 600.0, 700.0], &[0.1, 0.5, 0.9, 0.2], false, false);
        assert!(close(e, [0.974322, 0.661608, 0.229711]), "{e}");
    }

    #[test]
    fn parse_errors_name_the_problem() {
        let loc = Loc { file: std::sync::Arc::new("s.xml".into()), line: 3, col: 5 };
        let err = parse_spectrum("400:0.1, 380:0.2", &loc).unwrap_err().to_string();
        assert!(err.starts_with("s.xml:3:5:") && err.contains("increase"), "{err}");
        let err = parse_spectrum("abc", &loc).unwrap_err().to_string();
        assert!(err.contains("not a number"), "{err}");
        assert_eq!(parse_spectrum(" 0.25 ", &loc).unwrap(), Spectrum::splat(0.25));
    }
}
