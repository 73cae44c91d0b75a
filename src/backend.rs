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

    /// The burn device of this backend, chosen explicitly (never `Device::default()`).
    ///
    /// `wgpu` is initialised by the model code that uses it (with a check and a fallback to
    /// flex, SPEC §10); this function returns the CPU device for it until then.
    pub fn device(self) -> burn::tensor::Device {
        match self {
            Backend::Flex => burn::tensor::Device::flex(),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            Backend::Ndarray => burn::tensor::Device::ndarray(),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => burn::tensor::Device::flex(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Tensor;

    #[test]
    fn flex_device_computes() {
        let device = Backend::parse("flex").unwrap().device();
        let a = Tensor::<2>::from_floats([[1.0, 2.0], [3.0, 4.0]], &device);
        let sum: f32 = a.clone().matmul(a).sum().into_scalar();
        // [[7, 10], [15, 22]] sums to 54.
        assert_eq!(sum, 54.0);
        assert_eq!(Backend::Flex.label(), DEFAULT_LABEL);
        assert!(Backend::parse("cuda").is_none());
    }
}
