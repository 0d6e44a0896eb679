//! Unit tests of the front end's tokens and scans.

use super::*;

fn scan_text(s: &str) -> Vec<Finding> {
    let text = format!("# 1 \"ctl.c\"\n{s}\n");
    scan(&tokens(&text), None)
}

#[test]
fn tokens_not_substrings() {
    assert!(
        scan_text("const char *s = \"long double __CPROVER_x #pragma GCC optimize\";").is_empty()
    );
    assert_eq!(scan_text("long double x;").len(), 1);
    assert_eq!(scan_text("double long x;").len(), 1);
    assert_eq!(scan_text("double y = 1.0L * 2;").len(), 1);
    assert!(scan_text("long n = 1L; double d = 1.0; float f = 2.0f;").is_empty());
    assert_eq!(scan_text("#pragma GCC optimize (\"O3\")").len(), 1);
    assert!(scan_text("#pragma GCC diagnostic push").is_empty());
    assert_eq!(scan_text("#pragma STDC FP_CONTRACT ON").len(), 1);
    assert!(scan_text("#pragma STDC FP_CONTRACT OFF").is_empty());
    assert_eq!(scan_text("#pragma clang fp contract(fast)").len(), 1);
    assert_eq!(
        scan_text("__attribute__((constructor)) static void init(void) {}").len(),
        1
    );
    assert_eq!(
        scan_text("__attribute__((__optimize__(\"fast-math\"), unused)) double f(double);").len(),
        1
    );
    assert!(scan_text("__attribute__ ((__nothrow__ , __leaf__)) double g(double);").is_empty());
    assert_eq!(scan_text("[[gnu::destructor]] void fini(void);").len(), 1);
    assert!(scan_text("[[maybe_unused]] static int a[2]; int b = a[a[0]];").is_empty());
    assert_eq!(
        scan_text("double nondet_portcheck_double(void) { return 0; }").len(),
        1
    );
    assert_eq!(scan_text("int k = __builtin_constant_p(3);").len(), 1);
    assert!(scan_text("int k = __builtin_isnan(x) + __builtin_expect(y, 0);").is_empty());
    // System headers are not the project's.
    let sys = "# 1 \"/usr/include/math.h\" 1 3 4\nlong double sqrtl(long double);\n# 2 \"ctl.c\" 2\nint x;\n";
    assert!(scan(&tokens(sys), None).is_empty());
}

#[test]
fn flags_are_an_allow_list() {
    for ok in [
        "-O1",
        "-O3",
        "-Os",
        "-Wall",
        "-ffunction-sections",
        "-fPIC",
        "-m64",
        "-Iinc",
        "-DX=1",
        "-std=c11",
        "-gdwarf-4",
    ] {
        assert!(flag_allowed(ok), "{ok}");
    }
    for bad in [
        "-ffast-math",
        "-Ofast",
        "-ffp-contract=fast",
        "-funsafe-math-optimizations",
        "-ffinite-math-only",
        "-fno-signed-zeros",
        "-freciprocal-math",
        "-fassociative-math",
        "-mfpmath=387",
        "-Wp,-DX",
        "-march=native",
        "-funsigned-char",
    ] {
        assert!(!flag_allowed(bad), "{bad}");
    }
}

#[test]
fn reserved_defines() {
    assert!(reserved_define("__CPROVER_assert").is_some());
    assert!(reserved_define("nondet_portcheck_double").is_some());
    assert!(reserved_define("abort").is_some());
    assert!(reserved_define("double").is_some());
    assert!(reserved_define("ACC_FAST").is_none());
    assert!(reserved_define("PORTCHECK_VHC_vhc1").is_none());
}

#[test]
fn renames_identifiers_only() {
    let t = "double nondet_portcheck_double(void);\nx = nondet_portcheck_double(); s = \"nondet_portcheck_double\"; nondet_portcheck_double_x;";
    let r = rename_ident(t, HARNESS_NONDET, "nondet_portcheck_double_ab");
    assert_eq!(r.matches("nondet_portcheck_double_ab(").count(), 2);
    assert!(r.contains("\"nondet_portcheck_double\"") && r.contains("nondet_portcheck_double_x;"));
}
