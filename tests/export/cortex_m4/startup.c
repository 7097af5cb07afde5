/* The bare-metal side of the export's target test on an MPS2 Cortex-M4 board model (QEMU
 * mps2-an386): vector table, reset (FPU on, .data copied, .bss zeroed, stack painted), ARM
 * semihosting for files and the exit code, SysTick as the counter the harness reads around
 * each query, and the memcpy/memset a freestanding C compiler may call. No C library. */
#include <stddef.h>
#include <stdint.h>

/* The loops below implement strlen, memcpy, memset and memmove: they must not be turned back
 * into calls of themselves. */
#pragma GCC optimize("no-tree-loop-distribute-patterns")

int main(void);
size_t strlen(const char* s);

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;

#define SYSTICK_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYSTICK_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYSTICK_CVR (*(volatile uint32_t*)0xE000E018u)
#define STACK_PAINT 0x5AFE57ACu
#define PAINTED_BYTES (64u * 1024u)

/* ---- semihosting (ARM DUI 0471: bkpt 0xAB, operation in r0, argument block in r1) ---- */
static int32_t semihost(int32_t op, const void* arg) {
  register int32_t r0 __asm__("r0") = op;
  register const void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

int32_t semihost_open(const char* path, int32_t write) {
  const uint32_t args[3] = {(uint32_t)path, write ? 5u : 1u,
                            (uint32_t)strlen(path)}; /* "wb" : "rb" */
  return semihost(0x01, args);
}

/* 0 when every byte was transferred. */
int32_t semihost_read(int32_t handle, void* buffer, uint32_t bytes) {
  const uint32_t args[3] = {(uint32_t)handle, (uint32_t)buffer, bytes};
  return semihost(0x06, args);
}

int32_t semihost_write(int32_t handle, const void* buffer, uint32_t bytes) {
  const uint32_t args[3] = {(uint32_t)handle, (uint32_t)buffer, bytes};
  return semihost(0x05, args);
}

void semihost_close(int32_t handle) {
  const uint32_t args[1] = {(uint32_t)handle};
  (void)semihost(0x02, args);
}

void semihost_print(const char* text) {
  (void)semihost(0x04, text);
}

static void semihost_exit(int code) {
  /* SYS_EXIT: ADP_Stopped_ApplicationExit ends with status 0, RunTimeErrorUnknown with 1. */
  (void)semihost(0x18, (const void*)(code == 0 ? 0x20026u : 0x20023u));
  for (;;) {
  }
}

/* ---- the counter: SysTick on the processor clock, which QEMU's -icount ties to the number
 * of executed instructions (the harness calibrates the ratio with calibration_loop) ---- */
uint32_t cycle_counter(void) {
  return SYSTICK_CVR;
}

/* Counter ticks of 10000 iterations of a two-instruction loop (subs, bne): 20000 instructions
 * plus one empty measurement. */
uint32_t calibration_loop(void) {
  uint32_t n = 10000u;
  const uint32_t a = cycle_counter();
  __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
  return (a - cycle_counter()) & 0xFFFFFFu;
}

/* Deepest stack use since reset: the painted words below the stack top that were overwritten. */
uint32_t stack_high_water(void) {
  const uint32_t* p = (const uint32_t*)((uintptr_t)&_estack - PAINTED_BYTES);
  while (p < &_estack && *p == STACK_PAINT) ++p;
  return (uint32_t)((uintptr_t)&_estack - (uintptr_t)p);
}

size_t strlen(const char* s) {
  size_t n = 0;
  while (s[n] != '\0') ++n;
  return n;
}

/* Word by word where both pointers are aligned (the tables' and the workspace's reals are),
 * byte by byte otherwise, as a C library's memcpy would roughly cost. */
void* memcpy(void* dst, const void* src, size_t n) {
  uint8_t* d = (uint8_t*)dst;
  const uint8_t* s = (const uint8_t*)src;
  if ((((uintptr_t)d | (uintptr_t)s) & 3u) == 0u) {
    uint32_t* dw = (uint32_t*)dst;
    const uint32_t* sw = (const uint32_t*)src;
    for (; n >= 4u; n -= 4u) *dw++ = *sw++;
    d = (uint8_t*)dw;
    s = (const uint8_t*)sw;
  }
  while (n--) *d++ = *s++;
  return dst;
}

void* memset(void* dst, int c, size_t n) {
  uint8_t* d = (uint8_t*)dst;
  if (((uintptr_t)d & 3u) == 0u) {
    const uint32_t w = 0x01010101u * (uint8_t)c;
    uint32_t* dw = (uint32_t*)dst;
    for (; n >= 4u; n -= 4u) *dw++ = w;
    d = (uint8_t*)dw;
  }
  while (n--) *d++ = (uint8_t)c;
  return dst;
}

void* memmove(void* dst, const void* src, size_t n) {
  uint8_t* d = (uint8_t*)dst;
  const uint8_t* s = (const uint8_t*)src;
  if (d < s) {
    while (n--) *d++ = *s++;
  } else {
    while (n--) d[n] = s[n];
  }
  return dst;
}

void reset_c(void) {
  uint32_t* src = &_sidata;
  uint32_t* dst;
  volatile uint32_t* paint = (volatile uint32_t*)((uintptr_t)&_estack - PAINTED_BYTES);
  uint32_t here;
  for (dst = &_sdata; dst < &_edata;) *dst++ = *src++;
  for (dst = &_sbss; dst < &_ebss;) *dst++ = 0u;
  /* Paint the stack region below this frame (leaving 256 bytes of margin). */
  while ((uintptr_t)paint + 256u < (uintptr_t)&here) *paint++ = STACK_PAINT;
  SYSTICK_RVR = 0xFFFFFFu;
  SYSTICK_CVR = 0u;
  SYSTICK_CSR = 5u; /* enabled, processor clock, no interrupt */
  semihost_exit(main());
}

/* Enables the FPU (CPACR: CP10, CP11 full access) before any C code can touch it. */
__attribute__((naked)) void Reset_Handler(void) {
  __asm__ volatile(
      "ldr r0, =0xE000ED88\n\t"
      "ldr r1, [r0]\n\t"
      "orr r1, r1, #(0xF << 20)\n\t"
      "str r1, [r0]\n\t"
      "dsb\n\t"
      "isb\n\t"
      "b reset_c\n\t");
}

void Fault_Handler(void) {
  semihost_print("fault\n");
  semihost_exit(1);
}

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_estack),
    Reset_Handler,
    Fault_Handler,
    Fault_Handler,
    Fault_Handler,
    Fault_Handler,
    Fault_Handler,
    0,
    0,
    0,
    0,
    Fault_Handler,
    Fault_Handler,
    0,
    Fault_Handler,
    Fault_Handler};
