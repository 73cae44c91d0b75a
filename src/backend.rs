//! The tensor backend: burn on the CPU (`flex`) by default, `ndarray` or `wgpu` when compiled in.
//!
//! The device is always chosen explicitly (never `Device::default()`, which prefers wgpu).

/// The label of the default backend, part of the keys of steps that use tensors.
pub const DEFAULT_LABEL: &str = "flex-f32";

/// The backends mochi can run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// burn's CPU backend `flex` (default).
    Flex,
    /// burn-ndarray (deprecated upstream; selectable with the `ndarray` feature).
    #[cfg(feature = "ndarray")]
    Ndarray,
    /// burn-wgpu (with the `wgpu` feature and a GPU).
    #[cfg(feature = "wgpu")]
    Wgpu,
}

impl Backend {
    /// Parse a backend name (`flex`, `ndarray`, `wgpu`).
    pub fn parse(name: &str) -> Option<Backend> {
        match name {
            "flex" | "cpu" => Some(Backend::Flex),
            #[cfg(feature = "ndarray")]
            "ndarray" => Some(Backend::Ndarray),
            #[cfg(feature = "wgpu")]
            "wgpu" => Some(Backend::Wgpu),
            _ => None,
        }
    }

    /// The label hashed into keys: backend and precision.
    pub fn label(self) -> &'static str {
        match self {
            Backend::Flex => DEFAULT_LABEL,
            #[cfg(feature = "ndarray")]
            Backend::Ndarray => "ndarray-f32",
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => "wgpu-f32",
        }
    }
}
