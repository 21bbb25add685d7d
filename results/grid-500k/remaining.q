window-close-v3 motion-progress 2 30
window-close-v3 default 2 30
