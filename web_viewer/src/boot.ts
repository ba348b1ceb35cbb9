// Entry point: with ?emulate an emulated headset (IWER) is installed first, then the viewer.
async function boot(): Promise<void> {
  if (new URLSearchParams(location.search).has('emulate')) await import('./emulator');
  await import('./main');
}
boot().catch((e) => {
  const status = document.getElementById('status');
  if (status) status.textContent = `the viewer failed to start: ${String(e)}`;
  console.error(e);
});
