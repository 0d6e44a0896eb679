//! Exact C literals: a double reaches C as the hex-float literal of its bits,
//! so the C sees the same number as the Rust that computed it.

/// The exact C hex-float literal of `x` (`%a` style), e.g. `0x1.999999999999ap-4`.
pub fn hexf(x: f64) -> String {
    assert!(
        x.is_finite(),
        "only finite numbers go into a harness, got {x}"
    );
    let bits = x.to_bits();
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    if exp == 0 && frac == 0 {
        return format!("{sign}0x0p+0");
    }
    let (lead, e) = if exp == 0 {
        (0, -1022)
    } else {
        (1, exp - 1023)
    };
    let mut digits = format!("{frac:013x}");
    while digits.ends_with('0') {
        digits.pop();
    }
    let dot = if digits.is_empty() {
        String::new()
    } else {
        format!(".{digits}")
    };
    format!("{sign}0x{lead}{dot}p{e:+}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use portcheck_float::interval::{next_down, next_up};

    #[test]
    fn hex_literals_are_exact() {
        assert_eq!(hexf(1.0), "0x1p+0");
        assert_eq!(hexf(-2.0), "-0x1p+1");
        assert_eq!(hexf(0.1), "0x1.999999999999ap-4");
        assert_eq!(hexf(0.0), "0x0p+0");
        assert_eq!(hexf(-0.0), "-0x0p+0");
        assert_eq!(hexf(f64::from_bits(1)), "0x0.0000000000001p-1022");
        assert_eq!(hexf(f64::MAX), "0x1.fffffffffffffp+1023");
        assert_eq!(next_up(1.0), 1.0 + f64::EPSILON);
        assert_eq!(next_down(1.0), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(next_up(-1.0), -1.0 + f64::EPSILON / 2.0);
    }

    /// Compile a C program that parses our literals and compare bit patterns.
    #[test]
    fn hex_literals_round_trip_through_c() {
        let xs = [
            0.1,
            -1.0 / 3.0,
            130.0 / 3.6,
            5e-324,
            1e300,
            -0.0,
            0.95 * 0.2,
        ];
        let dir = tempfile::tempdir().unwrap();
        let body: String = xs
            .iter()
            .map(|x| format!("  {{ double d = {}; unsigned long long b; memcpy(&b, &d, 8); printf(\"%016llx\\n\", b); }}\n", hexf(*x)))
            .collect();
        let src = format!(
            "#include <stdio.h>\n#include <string.h>\nint main(void){{\n{body}return 0;}}\n"
        );
        std::fs::write(dir.path().join("t.c"), src).unwrap();
        let exe = dir.path().join("t");
        let st = std::process::Command::new("cc")
            .arg("-o")
            .arg(&exe)
            .arg(dir.path().join("t.c"))
            .status()
            .unwrap();
        assert!(st.success());
        let out = std::process::Command::new(&exe).output().unwrap();
        let got: Vec<u64> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| u64::from_str_radix(l, 16).unwrap())
            .collect();
        assert_eq!(got, xs.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
    }
}
