/* MPS2-AN385/AN386: 4 MiB of flash at 0, 4 MiB of RAM at 0x20000000. RAM is cut to 16 KiB,
   what a small Cortex-M part has: statics and the stack (which cortex-m-rt starts at the top
   of RAM) must fit in it, and the painted stack shows how close they come; the bench fails a
   run whose stack used it all. The firmware's budgets (48 KiB of flash, 8 KiB of RAM) are
   checked on the built image and the measured stack (`lynx-hil size`), so an image over
   budget still builds and is reported. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4096K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
