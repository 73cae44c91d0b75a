//! The tensor backend: burn on the CPU (`flex`) by default, `ndarray` or `wgpu` when compiled in.
//!
//! The one device chooser ([`Backend::device`], [`device_named`]): the device is always chosen
//! explicitly (never `Device::default()`, which prefers wgpu).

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

    /// The burn device of this backend and its label (backend and precision), chosen explicitly
    /// (never `Device::default()`). `wgpu` must answer a probe (a small sum); when no GPU
    /// answers, flex is used with a warning.
    pub fn device(self) -> (burn::tensor::Device, &'static str) {
        match self {
            Backend::Flex => (burn::tensor::Device::flex(), DEFAULT_LABEL),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            Backend::Ndarray => (burn::tensor::Device::ndarray(), "ndarray-f32"),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => {
                let probe = std::panic::catch_unwind(|| {
                    let d = burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice);
                    let x = burn::tensor::Tensor::<1>::from_floats([1.0, 2.0], &d);
                    let _: f32 = x.sum().into_scalar();
                    d
                });
                match probe {
                    Ok(d) => (d, "wgpu-f32"),
                    Err(_) => {
                        tracing::warn!("no wgpu device answered; running on flex (CPU)");
                        Backend::Flex.device()
                    }
                }
            }
        }
    }
}

/// The device named `name` ([`Backend::parse`]) and its label; a name not compiled in (e.g.
/// `wgpu` without the `wgpu` feature) falls back to flex with a warning.
pub fn device_named(name: &str) -> (burn::tensor::Device, &'static str) {
    match Backend::parse(name) {
        Some(b) => b.device(),
        None => {
            tracing::warn!("backend `{name}` is not built in; running on flex (CPU)");
            Backend::Flex.device()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Tensor;

    #[test]
    fn flex_device_computes() {
        let (device, label) = Backend::parse("flex").unwrap().device();
        let a = Tensor::<2>::from_floats([[1.0, 2.0], [3.0, 4.0]], &device);
        let sum: f32 = a.clone().matmul(a).sum().into_scalar();
        // [[7, 10], [15, 22]] sums to 54.
        assert_eq!(sum, 54.0);
        assert_eq!(label, DEFAULT_LABEL);
        assert!(Backend::parse("cuda").is_none());
    }
}
