// Loaded only with ?emulate (tests, demos without a headset): IWER's Meta Quest 3 with hand
// tracking stands in for navigator.xr before the viewer starts.
import { XRDevice, metaQuest3 } from 'iwer';

const device = new XRDevice(metaQuest3);
device.installRuntime({ forceInstall: true });  // Chromium has a (device-less) navigator.xr
device.primaryInputMode = 'hand';
device.position.set(0, 1.6, 0);
(window as unknown as { fusionXrDevice: XRDevice }).fusionXrDevice = device;
