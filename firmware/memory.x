/* STM32F405RG (Crazyflie 2.x): 1 MiB flash, 128 KiB SRAM (SRAM1 112 KiB +
 * SRAM2 16 KiB, contiguous), 64 KiB core-coupled RAM (CCM). The image for
 * QEMU (feature `qemu`) uses memory-qemu.x instead: QEMU 7.2's
 * netduinoplus2 maps no CCM but 192 KiB of SRAM, so there the same 64 KiB
 * stack sits in SRAM above the real part's 128 KiB.
 *
 * .data and .bss (the node) go to SRAM; the stack gets the whole CCM, which
 * no DMA can reach anyway. It grows down from 0x1001_0000 towards
 * 0x1000_0000, below which nothing is mapped: an overflow faults instead of
 * silently running into the statics. */
MEMORY
{
  FLASH  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
  CCMRAM : ORIGIN = 0x10000000, LENGTH = 64K
}

_stack_start = ORIGIN(CCMRAM) + LENGTH(CCMRAM);
/* Lowest stack address (cortex-m-rt checks it; the stack painting in
 * src/image.rs paints from here). */
_stack_end = ORIGIN(CCMRAM);
