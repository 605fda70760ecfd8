//! Which vector instruction sets our kernels may use: what the CPU has (detected at run time),
//! capped by the environment variable `FOOTPRINTS_MAX_ISA`.
//!
//! `FOOTPRINTS_MAX_ISA=avx2` keeps our AVX-512 code (the `wide!` loops, the AVX-512 block of the
//! direct convolution) off, so that the AVX2 paths can be measured and tested on a CPU that has
//! AVX-512. `avx512` or unset: whatever the CPU has. Any other value: a warning on stderr, then
//! as unset. The variable is read once per process, on first use.
//!
//! faer's GEMM is not capped: faer 0.24 (and the `private-gemm-x86`, `nano-gemm` and `gemm`
//! crates it dispatches to) picks its kernels with `is_x86_feature_detected!("avx512f")` at
//! each call, with no setting to lower it. Under the cap, the im2col + GEMM convolutions and
//! every matmul therefore still run faer's AVX-512 kernels on an AVX-512 CPU.

use std::sync::OnceLock;

/// The environment variable read by `cap`.
pub const MAX_ISA_VAR: &str = "FOOTPRINTS_MAX_ISA";

/// The widest instruction set our kernels may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IsaCap {
    /// AVX2 + FMA at most (what the build targets).
    Avx2,
    /// Whatever the CPU has.
    Native,
}

/// The cap for a value of `FOOTPRINTS_MAX_ISA` (`None`: unset). Case and surrounding blanks do
/// not matter, and an empty value counts as unset; `Err` holds the warning for any other value.
pub fn parse_cap(value: Option<&str>) -> Result<IsaCap, String> {
    let Some(v) = value.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(IsaCap::Native);
    };
    match v.to_ascii_lowercase().as_str() {
        "avx2" => Ok(IsaCap::Avx2),
        "avx512" => Ok(IsaCap::Native),
        _ => Err(format!(
            "warning: {MAX_ISA_VAR}={v:?} is not one of `avx2`, `avx512`; ignoring it (using \
             what the CPU has)"
        )),
    }
}

/// The process's cap: `FOOTPRINTS_MAX_ISA` read and parsed on the first call (a bad value
/// warns once, on that call).
pub fn cap() -> IsaCap {
    static CAP: OnceLock<IsaCap> = OnceLock::new();
    *CAP.get_or_init(|| {
        // A value that is not Unicode cannot be one of the accepted ones.
        let raw = std::env::var_os(MAX_ISA_VAR).map(|v| v.to_string_lossy().into_owned());
        parse_cap(raw.as_deref()).unwrap_or_else(|warning| {
            eprintln!("{warning}");
            IsaCap::Native
        })
    })
}

/// Whether our AVX-512 code may run: the CPU has AVX-512F and the cap allows it.
#[inline(always)]
pub fn has_avx512() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| cpu_has_avx512() && cap() == IsaCap::Native)
}

/// Whether the CPU has AVX-512F, whatever the cap (for code that must check before running
/// AVX-512 instructions, e.g. tests of both kernels).
pub fn cpu_has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU has AVX2 and FMA. The build targets them, but a build with other flags may
/// still run elsewhere, so the AVX2 kernels check.
pub fn cpu_has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_parses_to_its_cap() {
        assert_eq!(parse_cap(None), Ok(IsaCap::Native));
        assert_eq!(parse_cap(Some("")), Ok(IsaCap::Native));
        assert_eq!(parse_cap(Some("  ")), Ok(IsaCap::Native));
        assert_eq!(parse_cap(Some("avx2")), Ok(IsaCap::Avx2));
        assert_eq!(parse_cap(Some(" AVX2\n")), Ok(IsaCap::Avx2));
        assert_eq!(parse_cap(Some("avx512")), Ok(IsaCap::Native));
        assert_eq!(parse_cap(Some("Avx512")), Ok(IsaCap::Native));
    }

    #[test]
    fn a_bad_value_warns_with_the_variable_and_the_accepted_values() {
        for bad in ["sse2", "avx-2", "avx2,avx512", "1"] {
            let warning = parse_cap(Some(bad)).expect_err(bad);
            for needed in [MAX_ISA_VAR, "avx2", "avx512", bad] {
                assert!(warning.contains(needed), "{warning:?} lacks {needed:?}");
            }
        }
    }

    #[test]
    fn the_cap_never_enables_what_the_cpu_lacks() {
        assert!(!has_avx512() || cpu_has_avx512());
        if cap() == IsaCap::Avx2 {
            assert!(!has_avx512());
        }
    }
}
