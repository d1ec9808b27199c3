/* QEMU's mps2-an500 (AN500, Cortex-M7): ZBT SSRAM1 (4 MiB at 0) holds the code and the vector
   table, ZBT SSRAM2/3 (4 MiB at 0x2000_0000) the data and the stack, and the 16 MiB PSRAM at
   0x6000_0000 the replay recording, which is test data rather than part of the firmware. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
  PSRAM : ORIGIN = 0x60000000, LENGTH = 16M
}

SECTIONS
{
  .replay : ALIGN(8)
  {
    KEEP(*(.replay .replay.*));
  } > PSRAM
} INSERT AFTER .rodata;
