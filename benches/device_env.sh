# Sourced by the device scripts (benches/device_gpu.sh, benches/device_sim.sh): the Vulkan
# loader unpacked from the carried .gl/ packages (see the device notes), the NVIDIA ICD where
# the machine has one, and the machine's description in $OUT/machine.txt.
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
[ -f "$icd" ] && export VK_DRIVER_FILES=$icd
{ nvidia-smi -L; date -u; nproc; lscpu | grep 'Model name'; } > "$OUT/machine.txt" 2>&1
