//! The wgpu device: created from the environment or handed over by the caller,
//! with every failure turned into an [`Error`] and every wait bounded.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::error::{Error, Result};

/// Default bound on any single wait for the GPU.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(120);

/// A wgpu device and queue with casteljau's error handling installed: errors
/// outside an error scope are collected instead of panicking (wgpu's default), a
/// lost device is recorded, and polls time out.
#[derive(Debug, Clone)]
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter_info: Option<wgpu::AdapterInfo>,
    /// [`GpuContext::maps_primary_buffers`].
    maps_primary: bool,
    uncaptured: Arc<Mutex<Option<String>>>,
    lost: Arc<Mutex<Option<String>>>,
    timeout: Duration,
}

/// Which [`GpuContext`] (or a clone of it) made an object.
#[derive(Debug, Clone)]
pub(crate) struct ContextToken(std::sync::Weak<Mutex<Option<String>>>);

/// The adapters wgpu finds for the backends in `WGPU_BACKEND` (all when unset or
/// empty).
pub fn list_adapters() -> Vec<wgpu::AdapterInfo> {
    let instance = instance_from_env();
    pollster::block_on(instance.enumerate_adapters(backends_from_env()))
        .iter()
        .map(|a| a.get_info())
        .collect()
}

/// Whether an adapter of this type works in the host's own memory (a CPU
/// adapter such as lavapipe, or an integrated GPU), so that mapping the buffers
/// its shaders use costs nothing on their side. wgpu's `MAPPABLE_PRIMARY_BUFFERS`
/// is "only beneficial on systems that share memory between CPU and GPU" and
/// "can severely hinder performance" elsewhere (its documentation).
pub(crate) fn shares_host_memory(device_type: wgpu::DeviceType) -> bool {
    matches!(
        device_type,
        wgpu::DeviceType::Cpu | wgpu::DeviceType::IntegratedGpu
    )
}

fn backends_from_env() -> wgpu::Backends {
    // (Empty is taken as unset: wgpu reads it as no backend at all.)
    match std::env::var("WGPU_BACKEND") {
        Ok(v) if !v.trim().is_empty() => wgpu::Backends::from_comma_list(&v),
        _ => wgpu::Backends::all(),
    }
}

fn instance_from_env() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = backends_from_env();
    wgpu::Instance::new(desc)
}

impl GpuContext {
    /// Opens a device from the environment: `WGPU_BACKEND` picks the backends
    /// (e.g. `vulkan`), `WGPU_ADAPTER_NAME` an adapter whose name contains it
    /// (case-insensitive); otherwise wgpu's default adapter. The adapter's own
    /// limits are requested, so large storage bindings are available.
    pub fn from_env() -> Result<Self> {
        let instance = instance_from_env();
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(name) if !name.is_empty() => {
                let wanted = name.to_lowercase();
                pollster::block_on(instance.enumerate_adapters(backends_from_env()))
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&wanted))
                    .ok_or_else(|| {
                        Error::NoAdapter(format!(
                            "no adapter's name contains WGPU_ADAPTER_NAME={name:?}"
                        ))
                    })?
            }
            _ => pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
                ..Default::default()
            }))
            .map_err(|e| Error::NoAdapter(e.to_string()))?,
        };
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("casteljau"),
            // Where the adapter's memory is the host's (lavapipe, an integrated
            // GPU), buffers the shaders use are mapped in place instead of going
            // through staging memory (DESIGN.md §6). wgpu offers the feature on
            // every Vulkan adapter; on a discrete GPU it would put those buffers
            // in host memory, which the shaders then read across the bus.
            required_features: if shares_host_memory(info.device_type) {
                adapter.features() & wgpu::Features::MAPPABLE_PRIMARY_BUFFERS
            } else {
                wgpu::Features::empty()
            },
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| Error::NoAdapter(format!("{} could not open a device: {e}", info.name)))?;
        let mut ctx = Self::from_device(device, queue);
        ctx.adapter_info = Some(info);
        Ok(ctx)
    }

    /// Whether the buffers the shaders use are mapped for writing and reading
    /// themselves: where the device has `MAPPABLE_PRIMARY_BUFFERS` and its memory
    /// is the host's ([`shares_host_memory`]; a caller's discrete GPU with the
    /// feature on goes through staging memory all the same).
    pub(crate) fn maps_primary_buffers(&self) -> bool {
        self.maps_primary
    }

    /// Uses the caller's device and queue. Make one context per device and clone
    /// it (a renderer takes the tessellator's: `GpuTessellator::context`):
    /// batches, resident tessellations and strokes are tied to the context that
    /// made them, and one on another context is refused, as wgpu cannot tell two
    /// devices of two instances apart. casteljau installs its own uncaptured-error
    /// handler and device-lost callback on it (replacing any the caller set): the
    /// renderer's own uncaptured errors on this device are then recorded there
    /// too (they no longer panic, as under wgpu's default handler) and come back as
    /// [`Error::Gpu`] from the next casteljau call. casteljau's own work runs
    /// inside error scopes, so a renderer may set its handler again after this
    /// call; only errors outside those scopes then go unseen by casteljau. The
    /// device needs at least 4 storage buffers per shader stage, 2D textures of
    /// 2,048 texels, 65,535 workgroups a dispatch dimension and workgroups of 64
    /// invocations ([`GpuTessellator::new`](super::GpuTessellator::new) names
    /// the limit otherwise; `wgpu::Limits::downlevel_defaults()` has them).
    /// Input and output go through staging memory unless the device was opened
    /// with `Features::MAPPABLE_PRIMARY_BUFFERS` and its adapter works in the
    /// host's memory (a CPU adapter or an integrated GPU): then the buffers
    /// themselves are mapped.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue) -> Self {
        let uncaptured = Arc::new(Mutex::new(None));
        let sink = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
        let lost = Arc::new(Mutex::new(None));
        let lost_sink = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut slot) = lost_sink.lock() {
                slot.get_or_insert_with(|| format!("{reason:?}: {message}"));
            }
        });
        let maps_primary = device
            .features()
            .contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS)
            && shares_host_memory(device.adapter_info().device_type);
        GpuContext {
            device,
            queue,
            maps_primary,
            adapter_info: None,
            uncaptured,
            lost,
            timeout: DEFAULT_TIMEOUT,
        }
    }

    /// The same context with another bound on each wait for the GPU.
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// The device.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// The adapter's description, when this context opened the device itself.
    pub fn adapter_info(&self) -> Option<&wgpu::AdapterInfo> {
        self.adapter_info.as_ref()
    }

    /// Largest buffer that can be bound as one storage binding, in bytes.
    pub fn max_binding_bytes(&self) -> u64 {
        let limits = self.device.limits();
        limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size)
    }

    /// What the objects this context makes (batches, resident tessellations,
    /// strokes) remember of it, to be refused by another ([`Self::check_device`]).
    pub(crate) fn token(&self) -> ContextToken {
        ContextToken(Arc::downgrade(&self.lost))
    }

    /// Fails unless `made` (the token of where `what` was made; `None`: not
    /// known) is this context's or a clone's: wgpu panics on another instance's
    /// resources and on others quietly computes nothing (wgpu's own device
    /// comparison is by an id that two instances share, so the context is what
    /// tells them apart).
    pub(crate) fn check_device(&self, made: Option<&ContextToken>, what: &str) -> Result<()> {
        match made {
            Some(t) if !std::sync::Weak::ptr_eq(&t.0, &Arc::downgrade(&self.lost)) => {
                Err(Error::InvalidArgument(format!(
                    "{what} was made on another GPU context (another device, or another \
                     GpuContext of it): use it with the tessellator or renderer that made it, \
                     or one sharing its context"
                )))
            }
            _ => Ok(()),
        }
    }

    /// Fails if the device was lost or an uncaptured error was recorded.
    pub(crate) fn check_health(&self) -> Result<()> {
        // A non-blocking poll runs pending callbacks, the device-lost one among them.
        let _ = self.device.poll(wgpu::PollType::Poll);
        if let Some(m) = self.lost.lock().ok().and_then(|s| s.clone()) {
            return Err(Error::DeviceLost(m));
        }
        if let Some(m) = self.uncaptured.lock().ok().and_then(|mut s| s.take()) {
            return Err(Error::Gpu(m));
        }
        Ok(())
    }

    /// Runs `f` inside validation and out-of-memory error scopes; an error in either
    /// becomes the matching [`Error`].
    pub(crate) fn scoped<T>(&self, f: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let validation = pollster::block_on(validation.pop());
        let oom = pollster::block_on(oom.pop());
        if let Some(e) = oom {
            return Err(Error::GpuOutOfMemory(e.to_string()));
        }
        if let Some(e) = validation {
            return Err(Error::GpuValidation(e.to_string()));
        }
        self.check_health()?;
        Ok(value)
    }

    /// Waits for `submission` with the context's timeout.
    pub(crate) fn wait(
        &self,
        submission: wgpu::SubmissionIndex,
        during: &'static str,
    ) -> Result<()> {
        match self.device.poll(wgpu::PollType::Wait {
            submission_index: Some(submission),
            timeout: Some(self.timeout),
        }) {
            Ok(_) => self.check_health(),
            Err(wgpu::PollError::Timeout) => Err(Error::Timeout {
                during,
                seconds: self.timeout.as_secs_f64(),
            }),
            Err(e) => Err(Error::Gpu(e.to_string())),
        }
    }

    /// Maps `buffer` (whose last use was in `submission`) for reading, waiting at
    /// most the timeout, and hands the bytes to `read`; unmaps afterwards.
    pub(crate) fn read_mapped<T>(
        &self,
        buffer: &wgpu::Buffer,
        size: u64,
        submission: wgpu::SubmissionIndex,
        read: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        if size == 0 {
            return Ok(read(&[]));
        }
        self.map(buffer, wgpu::MapMode::Read, size, Some(submission))?;
        let value = {
            let view = buffer
                .get_mapped_range(..size)
                .map_err(|e| Error::Gpu(format!("mapped range: {e}")));
            match view {
                Ok(view) => Ok(read(&view)),
                Err(e) => Err(e),
            }
        };
        buffer.unmap();
        value
    }

    /// Maps the first `size` bytes of each `(buffer, size)` (usage `MAP_WRITE`,
    /// on a device with `MAPPABLE_PRIMARY_BUFFERS`) for writing, waiting at most
    /// the timeout for the GPU to finish with them, and runs `write`, which takes
    /// views of them (`get_mapped_range_mut`); unmaps them all afterwards. Sizes
    /// must be non-zero.
    pub(crate) fn write_mapped<T>(
        &self,
        buffers: &[(&wgpu::Buffer, u64)],
        write: impl FnOnce() -> T,
    ) -> Result<T> {
        for (k, (buffer, size)) in buffers.iter().enumerate() {
            if let Err(e) = self.map(buffer, wgpu::MapMode::Write, *size, None) {
                buffers[..k].iter().for_each(|(b, _)| b.unmap());
                return Err(e);
            }
        }
        let value = write();
        buffers.iter().for_each(|(b, _)| b.unmap());
        Ok(value)
    }

    /// Maps `..size` of `buffer` in `mode`, waiting at most the timeout (for
    /// `submission`, else for the queue); on an error the buffer is not mapped.
    fn map(
        &self,
        buffer: &wgpu::Buffer,
        mode: wgpu::MapMode,
        size: u64,
        submission: Option<wgpu::SubmissionIndex>,
    ) -> Result<()> {
        let result = Arc::new(Mutex::new(None));
        let slot = result.clone();
        buffer.map_async(mode, ..size, move |r| {
            if let Ok(mut s) = slot.lock() {
                *s = Some(r);
            }
        });
        let waited = match submission {
            Some(submission) => self.wait(submission, "reading results back"),
            None => Ok(()),
        };
        if let Err(e) = waited {
            buffer.unmap();
            return Err(e);
        }
        // The callback runs inside a poll — possibly another thread's, still running
        // the callbacks when ours returns: poll until it has run, up to the timeout.
        let deadline = std::time::Instant::now() + self.timeout;
        let status = loop {
            if let Some(status) = result.lock().ok().and_then(|mut s| s.take()) {
                break Some(status);
            }
            let now = std::time::Instant::now();
            if now >= deadline {
                break None;
            }
            if self
                .device
                .poll(wgpu::PollType::Wait {
                    submission_index: None,
                    timeout: Some(deadline - now),
                })
                .is_err()
            {
                break result.lock().ok().and_then(|mut s| s.take());
            }
            std::thread::yield_now();
        };
        match status {
            Some(Ok(())) => Ok(()),
            Some(Err(e)) => Err(Error::Gpu(format!("buffer map failed: {e}"))),
            None => {
                // Cancel the pending map: the buffer must not stay mapped for the
                // next call.
                buffer.unmap();
                Err(Error::Timeout {
                    during: "mapping a buffer",
                    seconds: self.timeout.as_secs_f64(),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::shares_host_memory;

    #[test]
    fn only_adapters_in_host_memory_map_the_shaders_buffers() {
        use wgpu::DeviceType::*;
        assert!(shares_host_memory(Cpu));
        assert!(shares_host_memory(IntegratedGpu));
        for other in [DiscreteGpu, VirtualGpu, Other] {
            assert!(!shares_host_memory(other), "{other:?}");
        }
    }
}
