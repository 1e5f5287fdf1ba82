//! Stored calibrations and their output forms: a reflection is no transform, the
//! output format names, stored matrices, and PLUS device-set `<Transform>` elements.

use super::*;

#[test]
fn a_reflection_is_not_a_stored_transform() {
    let mut m = m44(I3, [1.0, 2.0, 150.0]);
    m[2][2] = -1.0;
    let txt: String = m
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    let Err(e) = export::read_matrix_txt(&txt) else {
        panic!("a reflection is refused");
    };
    assert!(e.contains("reflection"), "{e}");
    // A generic rotation with one axis reversed is a reflection too.
    let mut g = m44(R, [1.0, 2.0, 150.0]);
    for row in g.iter_mut().take(3) {
        row[0] = -row[0];
    }
    let txt: String = g
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    let Err(e) = export::read_matrix_txt(&txt) else {
        panic!("a generic reflection is refused");
    };
    assert!(e.contains("reflection"), "{e}");
    // The same with a proper rotation reads.
    m[2][2] = 1.0;
    let txt: String = m
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    assert!(export::read_matrix_txt(&txt).is_ok());
}

#[test]
fn output_format_aliases() {
    use export::OutFormat;
    for (alias, f) in [
        ("xml", OutFormat::PlusXml),
        ("plus", OutFormat::PlusXml),
        ("itk", OutFormat::ItkTfm),
        ("slicer", OutFormat::ItkTfm),
        ("matrix", OutFormat::MatrixTxt),
    ] {
        assert_eq!(alias.parse::<OutFormat>().ok(), Some(f), "{alias}");
    }
}

#[test]
fn stored_matrices_keep_their_numbers_and_nan_is_null() {
    let m = nalgebra::Matrix3::new(1.0, 2.0, 3.0, 4.0, f64::NAN, 6.0, 7.0, 8.0, 9.0);
    assert_eq!(
        calfile::matrix_json(&m),
        [
            [Some(1.0), Some(2.0), Some(3.0)],
            [Some(4.0), None, Some(6.0)],
            [Some(7.0), Some(8.0), Some(9.0)]
        ]
    );
}

/// A `<Transform>` element with no attributes (`<Transform/>`, `<Transform>`) is still
/// the file's one `<Transform>` element: the error is its missing matrix, not that
/// there is no such element.
#[test]
fn plus_xml_transform_without_attributes_is_an_element_without_a_matrix() {
    for text in [
        "<PlusConfiguration><CoordinateDefinitions><Transform/></CoordinateDefinitions></PlusConfiguration>",
        "<CoordinateDefinitions><Transform></Transform></CoordinateDefinitions>",
    ] {
        let e = crate::export::read_plus_xml(text).unwrap_err();
        assert_eq!(e, "the <Transform> element has no Matrix", "{text}");
    }
}
