/* mps2-an386 (QEMU `info mtree -f`): 4 MiB code SRAM at 0, 4 MiB data SRAM at
   0x20000000. A real STM32F4-class board has 1 MiB flash / 192 KiB RAM: see
   deploy/embedded/README.md, "memory.x", before flashing one. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
