//! Finding and opening an adapter: hardware first, software (lavapipe,
//! llvmpipe, WARP) only when the user asked for the GPU backend by name.

use crate::GpuRenderer;
use tvr_error::{FileError, Result};

/// Which adapters [`open`] may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Want {
    /// Only a hardware adapter (discrete, integrated or virtual GPU): what
    /// `--backend auto` tries before falling back to the CPU.
    Hardware,
    /// Any adapter, hardware preferred: `--backend gpu`.
    Any,
}

/// What the user and `tvr bench` see of an adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    /// The adapter's name (`NVIDIA H100`, `llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub name: String,
    /// Driver and its version.
    pub driver: String,
    /// `discrete`, `integrated`, `virtual`, `cpu` or `other`.
    pub device_type: String,
}

impl AdapterSummary {
    fn of(info: &wgpu::AdapterInfo) -> AdapterSummary {
        let device_type = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => "discrete",
            wgpu::DeviceType::IntegratedGpu => "integrated",
            wgpu::DeviceType::VirtualGpu => "virtual",
            wgpu::DeviceType::Cpu => "cpu",
            wgpu::DeviceType::Other => "other",
        };
        let driver = match (info.driver.is_empty(), info.driver_info.is_empty()) {
            (false, false) => format!("{} {}", info.driver, info.driver_info),
            (false, true) => info.driver.clone(),
            _ => info.driver_info.clone(),
        };
        AdapterSummary {
            name: info.name.clone(),
            driver,
            device_type: device_type.to_string(),
        }
    }

    /// Whether this is a real GPU rather than a software rasteriser.
    pub fn is_hardware(&self) -> bool {
        matches!(
            self.device_type.as_str(),
            "discrete" | "integrated" | "virtual"
        )
    }
}

/// Mesa's software Vulkan prints two error lines when `XDG_RUNTIME_DIR`
/// is unset or not a folder, and takes one or two threads at random
/// unless `LP_NUM_THREADS` says: give it a private runtime folder and all
/// cores before any driver loads (called before the render threads start).
fn settle_driver_environment() {
    let runtime_ok =
        std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if !runtime_ok {
        let uid = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("Uid:"))
                    .and_then(|l| l.split_whitespace().nth(1).map(String::from))
            })
            .unwrap_or_default();
        let dir = std::env::temp_dir().join(format!("tvr-runtime-{uid}"));
        if std::fs::create_dir_all(&dir).is_ok() {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        std::env::set_var("LP_NUM_THREADS", n.to_string());
    }
}

fn instance() -> wgpu::Instance {
    settle_driver_environment();
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::VULKAN;
    wgpu::Instance::new(desc)
}

/// Every Vulkan adapter of this machine, in the driver's order.
pub fn adapters() -> Vec<(wgpu::Adapter, AdapterSummary)> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::VULKAN))
        .into_iter()
        .map(|a| {
            let s = AdapterSummary::of(&a.get_info());
            (a, s)
        })
        .collect()
}

/// Opens the renderer on adapter `index` of [`adapters`] (which `want`
/// must allow), or else on hardware adapter `local_rank mod count` (so the
/// ranks of one node spread over its GPUs), or, with [`Want::Any`] and no
/// hardware adapter, on the first one of any kind. The error lists what
/// was found and gives the way out (`--backend cpu`).
pub fn open(want: Want, index: Option<usize>, local_rank: usize) -> Result<GpuRenderer> {
    let all = adapters();
    let listing = || {
        if all.is_empty() {
            "no Vulkan adapter was found (is a Vulkan driver installed? on Debian: mesa-vulkan-drivers libvulkan1)".to_string()
        } else {
            let names: Vec<String> = all
                .iter()
                .enumerate()
                .map(|(i, (_, s))| format!("{i}: {} ({})", s.name, s.device_type))
                .collect();
            format!("the adapters are {}", names.join(", "))
        }
    };
    let pick = match index {
        Some(i) => match all.get(i) {
            Some((_, s)) if want == Want::Any || s.is_hardware() => i,
            Some((_, s)) => {
                return Err(FileError::usage(format!(
                    "--gpu {i}: {} is a software adapter, used only with --backend gpu",
                    s.name
                )))
            }
            None => {
                return Err(FileError::usage(format!(
                    "--gpu {i}: there is no adapter {i}; {}",
                    listing()
                )))
            }
        },
        None => {
            let hardware: Vec<usize> = (0..all.len()).filter(|&i| all[i].1.is_hardware()).collect();
            if !hardware.is_empty() {
                hardware[local_rank % hardware.len()]
            } else if want == Want::Any && !all.is_empty() {
                0
            } else {
                return Err(FileError::usage(format!(
                    "no GPU to render on: {}; use --backend cpu",
                    listing()
                )));
            }
        }
    };
    let (adapter, summary) = all.into_iter().nth(pick).expect("picked from the list");
    GpuRenderer::on(adapter, summary)
}
