//! Unit tests of `prototype`.

use super::*;

fn proto(header: &str, entry: &str) -> Result<Prototype, PrototypeError> {
    let d = tempfile::tempdir().unwrap();
    let h = d.path().join("x.h");
    std::fs::write(&h, header).unwrap();
    read(
        &HeaderSpec {
            header: h,
            include_dirs: vec![],
            defines: vec![("FAST".into(), Some("1".into()))],
        },
        entry,
    )
}

#[test]
fn scalars_structs_and_pointers() {
    let p = proto(
            "#include <stdint.h>\ntypedef float real_t;\nstruct acc_out { double accel; int status; };\n\
             typedef struct { real_t v; float v_lead; int32_t cls; } acc_in_t;\n\
             void acc_step(const acc_in_t *in, double gap, struct acc_out *out, acc_in_t copy);\n",
            "acc_step",
        )
        .unwrap();
    assert_eq!(p.ret, CType::Void);
    assert_eq!(p.args.len(), 4);
    assert_eq!(p.args[0].name, "in");
    assert_eq!(
        p.signature(),
        "void acc_step(const acc_in_t * in, double gap, struct acc_out * out, acc_in_t copy)"
    );
    let CType::Pointer {
        pointee,
        writable: false,
    } = &p.args[0].ty
    else {
        panic!("{:?}", p.args[0].ty)
    };
    let CType::Struct { key, .. } = &**pointee else {
        panic!()
    };
    let def = &p.structs[key];
    assert_eq!(
        def.fields[0],
        Field {
            name: "v".into(),
            ty: CType::Scalar {
                kind: Scalar::Float,
                spelling: "real_t".into()
            }
        }
    );
    assert_eq!(
        def.fields[2].ty,
        CType::Scalar {
            kind: Scalar::Int,
            spelling: "int32_t".into()
        }
    );
}

#[test]
fn enums_are_integers_with_their_c_spelling() {
    let p = proto(
            "enum obj { CAR, PED };\ntypedef enum { A, B } mode_t2;\ndouble f(enum obj c, mode_t2 m, double *out);\n",
            "f",
        )
        .unwrap();
    let spell = |i: usize| match &p.args[i].ty {
        CType::Scalar {
            kind: Scalar::Int,
            spelling,
        } => spelling.clone(),
        t => panic!("{t:?}"),
    };
    assert_eq!(spell(0), "enum obj");
    assert_eq!(spell(1), "mode_t2");
    assert!(matches!(
        &p.args[2].ty,
        CType::Pointer { writable: true, .. }
    ));
}

#[test]
fn missing_function_is_reported() {
    let e = proto("double other(double v);\n", "acc_step")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`acc_step` is not declared"), "{e}");
    let e = proto("double acc_step(double v) {\n", "acc_step")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot parse header"), "{e}");
}

#[test]
fn defines_reach_the_preprocessor() {
    let p = proto(
        "#if FAST\nfloat acc_step(float v);\n#else\ndouble acc_step(double v);\n#endif\n",
        "acc_step",
    )
    .unwrap();
    assert_eq!(p.signature(), "float acc_step(float v)");
}
