/* STM32F405RG (the Crazyflie 2.x's MCU; QEMU `netduinoplus2`): 1 MiB of flash at 0x08000000
   (aliased at 0x0, where the core boots), 128 KiB of SRAM at 0x20000000 (SRAM1 112 KiB and SRAM2
   16 KiB, contiguous) and 64 KiB of core-coupled RAM at 0x10000000 (no DMA; this image leaves it
   unused). Through the Crazyflie's radio bootloader, which keeps the first 16 KiB of flash, an
   image starts at 0x08004000 with LENGTH = 1008K. */
MEMORY
{
  FLASH  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
  CCMRAM : ORIGIN = 0x10000000, LENGTH = 64K
}
