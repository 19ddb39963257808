/* memory.x for QEMU's netduinoplus2 (feature `qemu`). QEMU 7.2 maps the
 * F405's flash and 192 KiB of SRAM at 0x2000_0000 but no CCM at
 * 0x1000_0000. The statics keep the real part's 128 KiB of SRAM; the 64 KiB
 * stack, in CCM on the real part, goes to QEMU's SRAM above them. Same
 * sizes, same code: only the stack's address differs. */
MEMORY
{
  FLASH  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
  STACK  : ORIGIN = 0x20020000, LENGTH = 64K
}

_stack_start = ORIGIN(STACK) + LENGTH(STACK);
_stack_end = ORIGIN(STACK);
