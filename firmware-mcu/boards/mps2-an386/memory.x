/* QEMU mps2-an386 (an MPS2 board with a Cortex-M4F): ZBT SSRAM1 at 0x0 holds the code, ZBT SSRAM2/3
   at 0x20000000 the data. The board has 4 MiB of each; we give the linker 256 KiB of RAM so that
   painting the stack at boot is cheap. The budgets (64 KiB flash, 16 KiB RAM) are checked by
   measurement, not by this map: see README.md. A real part has its own map: boards/stm32f405/. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 256K
}
