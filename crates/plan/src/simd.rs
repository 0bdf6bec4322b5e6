use std::fmt;

/// An instruction set the plan's kernels can be compiled for.
///
/// [`StaticPlan::compile`](crate::StaticPlan::compile) takes the widest one
/// the machine has ([`SimdLevel::detected`]);
/// [`StaticPlan::compile_at`](crate::StaticPlan::compile_at) forces one, so
/// that every code path can be tested on a machine that has the widest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SimdLevel {
    /// No SIMD: one `f32` per vector.
    Scalar,
    /// x86-64-v3 (AVX2 and FMA): 8 `f32` lanes.
    X86V3,
    /// x86-64-v4 (AVX-512): 16 `f32` lanes.
    X86V4,
    /// aarch64 NEON: 4 `f32` lanes.
    Neon,
}

impl SimdLevel {
    /// Every level, narrowest first.
    pub const ALL: [SimdLevel; 4] = [
        SimdLevel::Scalar,
        SimdLevel::X86V3,
        SimdLevel::X86V4,
        SimdLevel::Neon,
    ];

    /// The widest level this machine supports.
    pub fn detected() -> SimdLevel {
        SimdLevel::of(pulp::Arch::new())
    }

    /// Whether this machine supports the level.
    pub fn is_available(self) -> bool {
        self.arch().is_some()
    }

    /// `f32` lanes of a vector at this level.
    pub fn lanes(self) -> usize {
        match self {
            SimdLevel::Scalar => 1,
            SimdLevel::X86V3 => 8,
            SimdLevel::X86V4 => 16,
            SimdLevel::Neon => 4,
        }
    }

    /// The `pulp` dispatcher for the level, if this machine has it.
    pub(crate) fn arch(self) -> Option<pulp::Arch> {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        {
            match self {
                SimdLevel::Scalar => Some(pulp::Arch::Scalar),
                SimdLevel::X86V3 => pulp::x86::V3::try_new().map(pulp::Arch::V3),
                SimdLevel::X86V4 => pulp::x86::V4::try_new().map(pulp::Arch::V4),
                SimdLevel::Neon => None,
            }
        }
        #[cfg(target_arch = "aarch64")]
        {
            match self {
                SimdLevel::Scalar => Some(pulp::Arch::Scalar),
                SimdLevel::Neon => pulp::aarch64::Neon::try_new().map(pulp::Arch::Neon),
                SimdLevel::X86V3 | SimdLevel::X86V4 => None,
            }
        }
        #[cfg(not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64")))]
        {
            (self == SimdLevel::Scalar).then(pulp::Arch::new)
        }
    }

    #[allow(unreachable_patterns)]
    fn of(arch: pulp::Arch) -> SimdLevel {
        match arch {
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            pulp::Arch::V3(_) => SimdLevel::X86V3,
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            pulp::Arch::V4(_) => SimdLevel::X86V4,
            #[cfg(target_arch = "aarch64")]
            pulp::Arch::Neon(_) => SimdLevel::Neon,
            _ => SimdLevel::Scalar,
        }
    }
}

impl fmt::Display for SimdLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SimdLevel::Scalar => "scalar",
            SimdLevel::X86V3 => "x86-64-v3 (AVX2)",
            SimdLevel::X86V4 => "x86-64-v4 (AVX-512)",
            SimdLevel::Neon => "aarch64 NEON",
        })
    }
}
