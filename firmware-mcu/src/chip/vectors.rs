//! The mps2-an386's interrupt vectors: the board wires 32 external interrupts to the NVIC.
//!
//! Without its `device` feature cortex-m-rt fills the table for the largest ARMv7-M part,
//! 240 vectors (960 bytes of flash). With it, the table is ours, sized for the board; a real
//! board's PAC (svd2rust) provides its own `__INTERRUPTS` in the same way. The firmware uses
//! no interrupts, so every vector is cortex-m-rt's `DefaultHandler`.

/// External interrupts of the mps2-an386 (QEMU's `num-irq` for the board, and AN386's list).
pub const IRQS: usize = 32;

unsafe extern "C" {
    fn DefaultHandler();
}

/// One vector: a handler, as cortex-m-rt lays them out after the 16 exception vectors.
#[repr(transparent)]
struct Vector(unsafe extern "C" fn());

#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
#[used]
static __INTERRUPTS: [Vector; IRQS] = [const { Vector(DefaultHandler) }; IRQS];
